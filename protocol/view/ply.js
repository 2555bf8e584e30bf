// Binary little-endian PLY as laminad writes it (float x y z, then faces as
// a uchar count and int indices), read straight into typed arrays. three's
// PLYLoader builds JavaScript arrays element by element, which for a
// 200,000-triangle skin costs most of the update budget. Anything else (ASCII,
// big-endian, other properties) returns null and the caller falls back to
// PLYLoader.
//
// No three.js here: this module also runs in the mesh worker
// (mesh_worker.js), where the page's import map does not apply.

const SIZES = { char: 1, uchar: 1, int8: 1, uint8: 1, short: 2, ushort: 2, int16: 2, uint16: 2,
  int: 4, uint: 4, int32: 4, uint32: 4, float: 4, float32: 4, double: 8, float64: 8 };

/// { position: Float32Array (x y z per vertex), index: Uint32Array (3 per
/// triangle) }, or null when the file is not in laminad's layout.
export function readSkinPly(buffer) {
  const bytes = new Uint8Array(buffer);
  const limit = Math.min(bytes.length, 4096);
  let end = -1;
  const marker = 'end_header\n';
  for (let i = 0; i + marker.length <= limit; i++) {
    let match = true;
    for (let k = 0; k < marker.length && match; k++) match = bytes[i + k] === marker.charCodeAt(k);
    if (match) { end = i + marker.length; break; }
  }
  if (end < 0) return null;
  const lines = new TextDecoder().decode(bytes.subarray(0, end)).split('\n').map((l) => l.trim());
  if (lines[0] !== 'ply' || !lines.includes('format binary_little_endian 1.0')) return null;
  let vertices = -1, faces = -1, element = null;
  const vertexProps = [];
  let faceList = null;
  for (const line of lines) {
    const f = line.split(/\s+/);
    if (f[0] === 'element') {
      element = f[1];
      if (element === 'vertex') vertices = Number(f[2]);
      else if (element === 'face') faces = Number(f[2]);
      else return null;
    } else if (f[0] === 'property' && element === 'vertex') {
      if (f[1] === 'list' || !(f[1] in SIZES)) return null;
      vertexProps.push({ name: f[2], type: f[1] });
    } else if (f[0] === 'property' && element === 'face') {
      if (f[1] !== 'list' || faceList) return null;
      faceList = { count: f[2], index: f[3] };
    }
  }
  const names = vertexProps.map((p) => p.name).join(' ');
  if (!(vertices >= 0 && faces >= 0) || !names.startsWith('x y z') || vertexProps.slice(0, 3).some((p) => p.type !== 'float'))
    return null;
  if (!faceList || SIZES[faceList.count] !== 1 || !['int', 'uint', 'int32', 'uint32'].includes(faceList.index)) return null;
  const stride = vertexProps.reduce((sum, p) => sum + SIZES[p.type], 0);
  const view = new DataView(buffer);
  if (end + vertices * stride + faces * 13 > buffer.byteLength) throw new Error('mesh: the PLY is shorter than its header says');

  const position = new Float32Array(vertices * 3);
  let at = end;
  for (let v = 0; v < vertices; v++, at += stride) {
    position[3 * v] = view.getFloat32(at, true);
    position[3 * v + 1] = view.getFloat32(at + 4, true);
    position[3 * v + 2] = view.getFloat32(at + 8, true);
  }
  const index = new Uint32Array(faces * 3);
  for (let t = 0; t < faces; t++) {
    if (at + 13 > buffer.byteLength || view.getUint8(at) !== 3) throw new Error(`mesh: face ${t} is not a triangle`);
    for (let k = 0; k < 3; k++) {
      const i = view.getUint32(at + 1 + 4 * k, true);
      if (i >= vertices) throw new Error(`mesh: face ${t} names vertex ${i} of ${vertices}`);
      index[3 * t + k] = i;
    }
    at += 13;
  }
  return { position, index };
}

/// GET the skin and read it: what the page needs to draw it, with the
/// moments (ms since the epoch, comparable across the page and a worker)
/// the body arrived and was read.
///   { status: 404 }                       no mesh yet
///   { status, revision, position, index } laminad's layout
///   { status, revision, body }            another layout: the page parses `body` with PLYLoader
/// A refusal (401/403) comes back as { status } too; other HTTP errors and
/// unreadable files throw with what went wrong.
export async function fetchSkin(url, token) {
  const response = await fetch(url, { headers: { Authorization: `Bearer ${token}` }, cache: 'no-store' });
  if (response.status === 401 || response.status === 403 || response.status === 404) return { status: response.status };
  if (!response.ok) throw new Error(`mesh: HTTP ${response.status}`);
  const revision = Number(response.headers.get('X-Lamina-Revision'));
  const body = await response.arrayBuffer();
  const fetchedAt = performance.timeOrigin + performance.now();
  const skin = readSkinPly(body);
  const parsedAt = performance.timeOrigin + performance.now();
  if (!skin) return { status: response.status, revision, body, fetchedAt, parsedAt };
  return { status: response.status, revision, position: skin.position, index: skin.index, fetchedAt, parsedAt };
}
