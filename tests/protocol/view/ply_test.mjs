// The live view's PLY reader (protocol/view/ply.js) against meshes written
// the way laminad writes them, and against the inputs it must refuse or
// leave to three's PLYLoader. It runs without three.js (the mesh worker
// imports it). Run: node --test tests/protocol/view/ply_test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { fetchSkin, readSkinPly, SkinPlyReader } from '../../../protocol/view/ply.js';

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
    else if (request.url === '/pieces') {   // chunked, no Content-Length, in three writes
      response.writeHead(200, { 'X-Lamina-Revision': '9' });
      response.write(body.subarray(0, 50));
      setTimeout(() => { response.write(body.subarray(50, 170)); setTimeout(() => response.end(body.subarray(170)), 20); }, 20);
    }
    else response.writeHead(500).end();
  });
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  const base = `http://127.0.0.1:${server.address().port}`;
  try {
    const skin = await fetchSkin(`${base}/mesh`, 'good');
    assert.equal(skin.revision, 7);
    assert.deepEqual(Array.from(skin.index), tetraFaces.flat());
    assert.ok(skin.fetchedAt <= skin.parsedAt);
    const pieces = await fetchSkin(`${base}/pieces`, 'good');
    assert.equal(pieces.revision, 9);
    assert.deepEqual(Array.from(pieces.position), tetra.flat());
    assert.deepEqual(Array.from(pieces.index), tetraFaces.flat());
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

// The reader as fetchSkin uses it: the file in pieces, split anywhere
// (inside the header, a vertex, a face), read the same as in one piece.
function inPieces(buffer, sizes) {
  const bytes = new Uint8Array(buffer);
  const pieces = [];
  for (let at = 0, k = 0; at < bytes.length; k++) {
    const size = Math.max(1, sizes[k % sizes.length]);
    pieces.push(bytes.slice(at, at + size));
    at += size;
  }
  return pieces;
}
function readInPieces(buffer, sizes, expectedBytes = 0) {
  const reader = new SkinPlyReader(expectedBytes);
  for (const piece of inPieces(buffer, sizes)) reader.push(piece);
  return reader;
}

test('a skin read in pieces as it arrives is the skin read whole', () => {
  // A grid big enough that pieces end in every part of the file.
  const vertices = [];
  const faces = [];
  for (let j = 0; j < 12; j++) for (let i = 0; i < 12; i++) vertices.push([i * 1.5, j * 0.25, Math.sin(i + j)]);
  for (let j = 0; j < 11; j++) for (let i = 0; i < 11; i++) {
    const a = 12 * j + i;
    faces.push([a, a + 1, a + 13], [a, a + 13, a + 12]);
  }
  const whole = ply(vertices, faces);
  const expected = readSkinPly(whole);
  assert.equal(expected.index.length, faces.length * 3);
  for (const sizes of [[1], [7], [13, 1, 64], [4096], [100000]]) {
    for (const hint of [0, whole.byteLength, 10]) {   // no Content-Length, the right one, a wrong one
      const skin = readInPieces(whole, sizes, hint).finish();
      assert.deepEqual(skin.position, expected.position, `pieces ${sizes}, hint ${hint}`);
      assert.deepEqual(skin.index, expected.index, `pieces ${sizes}, hint ${hint}`);
    }
  }
});

test('in pieces too, a file laminad did not write is handed back whole for PLYLoader', () => {
  const ascii = new TextEncoder().encode('ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n').buffer;
  const reader = readInPieces(ascii, [3]);
  assert.equal(reader.finish(), null);
  assert.deepEqual(new Uint8Array(reader.body()), new Uint8Array(ascii));
  // No end_header in the first 4096 bytes: not laminad's, however long it is.
  const noHeader = new Uint8Array(10000).fill(0x61).buffer;
  const long = readInPieces(noHeader, [1000]);
  assert.equal(long.finish(), null);
  assert.equal(long.body().byteLength, 10000);
});

test('in pieces, a broken face is refused when it arrives, and a short body at the end', () => {
  const reader = new SkinPlyReader();
  const pieces = inPieces(ply(tetra, [[0, 1, 2], [0, 1, 9]]), [40]);
  assert.throws(() => { for (const piece of pieces) reader.push(piece); }, /face 1 names vertex 9 of 4/);
  const whole = ply(tetra, tetraFaces);
  const short = readInPieces(whole.slice(0, whole.byteLength - 13), [5]);
  assert.throws(() => short.finish(), /shorter than its header says \(4 vertices and 4 faces declared, 4 and 3 received\)/);
});
