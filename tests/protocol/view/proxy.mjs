// The live view test's pass-through proxy in front of laminad:
//   node proxy.mjs LAMINAD_URL BIG_REVISION
// prints "proxy: URL" once it listens. Every request and the WebSocket go to
// laminad unchanged, except while a big mesh is set (PUT /__proxy/big-mesh
// with the PLY as body; DELETE to stop): then GET /api/v1/mesh answers that
// PLY as revision BIG_REVISION, over real loopback HTTP like laminad's own,
// and /api/v1/status reports that revision, so the page's status poll does
// not fetch the mesh again between the timed runs.
import http from 'node:http';
import net from 'node:net';

const [upstreamUrl, bigRevision] = process.argv.slice(2);
if (!upstreamUrl || !bigRevision) {
  console.error('usage: node proxy.mjs LAMINAD_URL BIG_REVISION');
  process.exit(2);
}
const upstream = new URL(upstreamUrl);
let bigMesh = null;

const proxy = http.createServer((request, response) => {
  if (request.url === '/__proxy/big-mesh') {
    if (request.method === 'DELETE') { bigMesh = null; response.writeHead(204).end(); return; }
    const chunks = [];
    request.on('data', (c) => chunks.push(c));
    request.on('end', () => { bigMesh = Buffer.concat(chunks); response.writeHead(204).end(); });
    return;
  }
  if (bigMesh && request.url.startsWith('/api/v1/mesh')) {
    response.writeHead(200, { 'Content-Type': 'application/octet-stream', 'Content-Length': bigMesh.length,
                              'X-Lamina-Revision': bigRevision, 'Cache-Control': 'no-store' });
    response.end(bigMesh);
    return;
  }
  const patchStatus = bigMesh && request.url.startsWith('/api/v1/status');
  const forward = http.request({ host: upstream.hostname, port: upstream.port, method: request.method, path: request.url,
                                 headers: request.headers }, (answer) => {
    if (!patchStatus || answer.statusCode !== 200) {
      response.writeHead(answer.statusCode, answer.headers);
      answer.pipe(response);
      return;
    }
    const chunks = [];
    answer.on('data', (c) => chunks.push(c));
    answer.on('end', () => {
      const status = JSON.parse(Buffer.concat(chunks).toString());
      status.mesh_revision = Number(bigRevision);
      const body = JSON.stringify(status);
      response.writeHead(200, { ...answer.headers, 'content-length': Buffer.byteLength(body) });
      response.end(body);
    });
  });
  forward.on('error', () => response.destroy());
  request.pipe(forward);
});

// A WebSocket upgrade: the request head is written to laminad as it came,
// then bytes flow both ways untouched.
proxy.on('upgrade', (request, socket, head) => {
  const peer = net.connect(Number(upstream.port), upstream.hostname, () => {
    let lines = `${request.method} ${request.url} HTTP/1.1\r\n`;
    for (let i = 0; i < request.rawHeaders.length; i += 2) lines += `${request.rawHeaders[i]}: ${request.rawHeaders[i + 1]}\r\n`;
    peer.write(`${lines}\r\n`);
    peer.write(head);
    socket.pipe(peer).pipe(socket);
  });
  peer.on('error', () => socket.destroy());
  socket.on('error', () => peer.destroy());
});

proxy.listen(0, '127.0.0.1', () => console.log(`proxy: http://127.0.0.1:${proxy.address().port}/`));
process.on('SIGTERM', () => process.exit(0));
