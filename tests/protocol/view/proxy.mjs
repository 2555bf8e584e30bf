// The live view test's pass-through proxy in front of laminad:
//   node proxy.mjs LAMINAD_URL BIG_REVISION
// prints "proxy: URL" once it listens. Every request and the WebSocket go to
// laminad unchanged, except while a big mesh is set (PUT /__proxy/big-mesh
// with the PLY as body; DELETE to stop): then GET /api/v1/mesh answers that
// PLY as revision BIG_REVISION, over real loopback HTTP like laminad's own,
// and /api/v1/status reports that revision, so the page's status poll does
// not fetch the mesh again between the timed runs.
//
// To test the page's reconnection: POST /__proxy/drop-events cuts every
// event stream passing through (both TCP connections, no close frame, as a
// pulled cable or a restarted router would) and answers {"dropped": N};
// GET /__proxy/upgrades answers the target of every WebSocket upgrade seen,
// in order ("/api/v1/events?since=42"). With ?lose=K the next event stream
// opened loses its first K events (text frames) on the way to the browser,
// as events lost between two machines would be.
import http from 'node:http';
import net from 'node:net';

const [upstreamUrl, bigRevision] = process.argv.slice(2);
if (!upstreamUrl || !bigRevision) {
  console.error('usage: node proxy.mjs LAMINAD_URL BIG_REVISION');
  process.exit(2);
}
const upstream = new URL(upstreamUrl);
let bigMesh = null;
let loseNext = 0;           // text frames the next event stream loses
const upgrades = [];        // request targets, in order
const streams = new Set();  // [browser socket, laminad socket] pairs still open

const proxy = http.createServer((request, response) => {
  if (request.url === '/__proxy/big-mesh') {
    if (request.method === 'DELETE') { bigMesh = null; response.writeHead(204).end(); return; }
    const chunks = [];
    request.on('data', (c) => chunks.push(c));
    request.on('end', () => { bigMesh = Buffer.concat(chunks); response.writeHead(204).end(); });
    return;
  }
  if (request.url.startsWith('/__proxy/drop-events') && request.method === 'POST') {
    loseNext = Number(new URL(request.url, 'http://proxy').searchParams.get('lose')) || 0;
    const dropped = streams.size;
    for (const [a, b] of streams) { a.destroy(); b.destroy(); }
    streams.clear();
    response.writeHead(200, { 'Content-Type': 'application/json' }).end(JSON.stringify({ dropped }));
    return;
  }
  if (request.url === '/__proxy/upgrades') {
    response.writeHead(200, { 'Content-Type': 'application/json' }).end(JSON.stringify(upgrades));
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
  upgrades.push(request.url);
  const peer = net.connect(Number(upstream.port), upstream.hostname, () => {
    let lines = `${request.method} ${request.url} HTTP/1.1\r\n`;
    for (let i = 0; i < request.rawHeaders.length; i += 2) lines += `${request.rawHeaders[i]}: ${request.rawHeaders[i + 1]}\r\n`;
    peer.write(`${lines}\r\n`);
    peer.write(head);
    socket.pipe(peer);
    if (lose > 0) peer.on('data', losingFrames(lose, socket));
    else peer.pipe(socket);
  });
  const lose = loseNext;
  loseNext = 0;
  const pair = [socket, peer];
  streams.add(pair);
  const forget = () => streams.delete(pair);
  socket.on('close', forget);
  peer.on('close', forget);
  peer.on('error', () => socket.destroy());
  socket.on('error', () => peer.destroy());
});

/// laminad's bytes to the browser, less the first `count` text frames after
/// the 101 answer. Server frames are never masked: a 2-byte head, then a
/// 16- or 64-bit length when the 7-bit one is 126 or 127.
function losingFrames(count, browser) {
  let buffer = Buffer.alloc(0);
  let handshake = true;
  return (chunk) => {
    if (count === 0) { browser.write(chunk); return; }
    buffer = Buffer.concat([buffer, chunk]);
    if (handshake) {
      const end = buffer.indexOf('\r\n\r\n');
      if (end < 0) return;
      browser.write(buffer.subarray(0, end + 4));
      buffer = buffer.subarray(end + 4);
      handshake = false;
    }
    while (count > 0 && buffer.length >= 2) {
      let length = buffer[1] & 0x7f;
      let at = 2;
      if (length === 126) { if (buffer.length < 4) return; length = buffer.readUInt16BE(2); at = 4; }
      else if (length === 127) { if (buffer.length < 10) return; length = Number(buffer.readBigUInt64BE(2)); at = 10; }
      if (buffer.length < at + length) return;
      const frame = buffer.subarray(0, at + length);
      buffer = buffer.subarray(at + length);
      if ((frame[0] & 0x0f) === 1) count--;   // a text frame: an event, lost
      else browser.write(frame);
    }
    if (count === 0 && buffer.length > 0) browser.write(buffer);
  };
}

proxy.listen(0, '127.0.0.1', () => console.log(`proxy: http://127.0.0.1:${proxy.address().port}/`));
process.on('SIGTERM', () => process.exit(0));
