// The live view's PLY reader (protocol/view/ply.js) against meshes written
// the way laminad writes them, and against the inputs it must refuse or
// leave to three's PLYLoader. It runs without three.js (the mesh worker
// imports it). Run: node --test tests/protocol/view/ply_test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { fetchSkin, readSkinPly } from '../../../protocol/view/ply.js';

// laminad's layout (reconstruct/mesh_io.cpp): float x y z, uchar count, int indices.
function ply(vertices, faces, { extraHeader = '', vertexProps = ['float x', 'float y', 'float z'], count = 3 } = {}) {
  const header = `ply\nformat binary_little_endian 1.0\ncomment lamina skin, mm\n${extraHeader}` +
    `element vertex ${vertices.length}\n${vertexProps.map((p) => `property ${p}\n`).join('')}` +
    `element face ${faces.length}\nproperty list uchar int vertex_indices\nend_header\n`;
  const head = new TextEncoder().encode(header);
  const buffer = new ArrayBuffer(head.length + vertices.length * 12 + faces.length * (1 + 4 * count));
  new Uint8Array(buffer).set(head);
  const view = new DataView(buffer);
  let at = head.length;
  for (const v of vertices) for (const c of v) { view.setFloat32(at, c, true); at += 4; }
  for (const f of faces) {
    view.setUint8(at, count); at += 1;
    for (let k = 0; k < count; k++) { view.setInt32(at, f[k] ?? 0, true); at += 4; }
  }
  return buffer;
}

const tetra = [[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]];
const tetraFaces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];

test('reads the vertices and triangles laminad writes', () => {
  const skin = readSkinPly(ply(tetra, tetraFaces));
  assert.ok(skin);
  assert.deepEqual(Array.from(skin.position), tetra.flat());
  assert.deepEqual(Array.from(skin.index), tetraFaces.flat());
});

test('an empty skin is an empty geometry, not an error', () => {
  const skin = readSkinPly(ply([], []));
  assert.equal(skin.position.length, 0);
  assert.equal(skin.index.length, 0);
});

test('a face naming a vertex that is not there is refused with its number', () => {
  assert.throws(() => readSkinPly(ply(tetra, [[0, 1, 4]])), /face 0 names vertex 4 of 4/);
});

test('a body shorter than its header says is refused', () => {
  const whole = ply(tetra, tetraFaces);
  assert.throws(() => readSkinPly(whole.slice(0, whole.byteLength - 5)), /shorter than its header/);
});

test('a polygon that is not a triangle is refused', () => {
  assert.throws(() => readSkinPly(ply(tetra, [[0, 1, 2, 3]], { count: 4 })), /face 0 is not a triangle/);
});

test('what is not laminad\'s layout is left to PLYLoader', () => {
  assert.equal(readSkinPly(new TextEncoder().encode('ply\nformat ascii 1.0\nend_header\n').buffer), null);
  assert.equal(readSkinPly(ply(tetra, tetraFaces, { vertexProps: ['double x', 'double y', 'double z'] })), null);
  assert.equal(readSkinPly(new TextEncoder().encode('not a ply at all').buffer), null);
});

test('extra vertex properties after x y z are skipped', () => {
  // Three floats x y z, then a float "confidence": a 16-byte stride.
  const vertices = tetra.map((v) => [...v, 0.5]);
  const header = 'ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n' +
    'property float z\nproperty float confidence\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n';
  const head = new TextEncoder().encode(header);
  const buffer = new ArrayBuffer(head.length + 4 * 16 + 13);
  new Uint8Array(buffer).set(head);
  const view = new DataView(buffer);
  let at = head.length;
  for (const v of vertices) for (const c of v) { view.setFloat32(at, c, true); at += 4; }
  view.setUint8(at, 3);
  [1, 2, 3].forEach((i, k) => view.setInt32(at + 1 + 4 * k, i, true));
  const skin = readSkinPly(buffer);
  assert.deepEqual(Array.from(skin.position), tetra.flat());
  assert.deepEqual(Array.from(skin.index), [1, 2, 3]);
});

test('fetchSkin: the skin, its revision, and what it could not get', async () => {
  const { createServer } = await import('node:http');
  const body = Buffer.from(ply(tetra, tetraFaces));
  const server = createServer((request, response) => {
    if (request.headers.authorization !== 'Bearer good') { response.writeHead(401).end(); return; }
    if (request.url === '/mesh') response.writeHead(200, { 'X-Lamina-Revision': '7' }).end(body);
    else if (request.url === '/ascii') response.writeHead(200, { 'X-Lamina-Revision': '8' }).end('ply\nformat ascii 1.0\nend_header\n');
    else if (request.url === '/none') response.writeHead(404).end();
    else response.writeHead(500).end();
  });
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  const base = `http://127.0.0.1:${server.address().port}`;
  try {
    const skin = await fetchSkin(`${base}/mesh`, 'good');
    assert.equal(skin.revision, 7);
    assert.deepEqual(Array.from(skin.index), tetraFaces.flat());
    assert.ok(skin.fetchedAt <= skin.parsedAt);
    const other = await fetchSkin(`${base}/ascii`, 'good');
    assert.equal(other.revision, 8);
    assert.ok(other.body instanceof ArrayBuffer && !other.position);
    assert.deepEqual(await fetchSkin(`${base}/none`, 'good'), { status: 404 });
    assert.deepEqual(await fetchSkin(`${base}/mesh`, 'bad'), { status: 401 });
    await assert.rejects(fetchSkin(`${base}/broken`, 'good'), /mesh: HTTP 500/);
  } finally {
    server.close();
  }
});
