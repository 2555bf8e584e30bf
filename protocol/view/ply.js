// Binary little-endian PLY as laminad writes it (float x y z, then faces as
// a uchar count and int indices), read straight into typed arrays, as its
// bytes arrive. three's PLYLoader builds JavaScript arrays element by
// element, which for a 200,000-triangle skin costs most of the update
// budget. Anything else (ASCII, big-endian, other properties) reads as null
// and the caller falls back to PLYLoader.
//
// No three.js here: this module also runs in the mesh worker
// (mesh_worker.js), where the page's import map does not apply.

const SIZES = { char: 1, uchar: 1, int8: 1, uint8: 1, short: 2, ushort: 2, int16: 2, uint16: 2,
  int: 4, uint: 4, int32: 4, uint32: 4, float: 4, float32: 4, double: 8, float64: 8 };
const MARKER = new TextEncoder().encode('end_header\n');
const HEADER_LIMIT = 4096;   // laminad's header is a few lines; past this it is not laminad's file
// The vertex floats are copied byte for byte into a Float32Array, which
// reads them in the platform's order: little-endian, like the file, on every
// browser's hardware. A big-endian platform reads them one by one.
const LITTLE_ENDIAN = new Uint8Array(new Uint16Array([1]).buffer)[0] === 1;

/// The layout of laminad's skin from the header text, or null when the file
/// is not in that layout.
function skinLayout(text) {
  const lines = text.split('\n').map((l) => l.trim());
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
  if (!(Number.isSafeInteger(vertices) && vertices >= 0 && Number.isSafeInteger(faces) && faces >= 0)) return null;
  if (!names.startsWith('x y z') || vertexProps.slice(0, 3).some((p) => p.type !== 'float')) return null;
  if (!faceList || SIZES[faceList.count] !== 1 || !['int', 'uint', 'int32', 'uint32'].includes(faceList.index)) return null;
  return { vertices, faces, stride: vertexProps.reduce((sum, p) => sum + SIZES[p.type], 0) };
}

/// Reads a skin PLY chunk by chunk while it downloads, so that reading it
/// costs almost nothing after its last byte: push(bytes) for each chunk as
/// it arrives, then finish().
///   finish() -> { position: Float32Array (x y z per vertex),
///                 index: Uint32Array (3 per triangle) }
///            -> null when the file is not laminad's layout; body() then
///               gives every byte received, for PLYLoader
/// A file in laminad's layout that breaks it (a face that is not a
/// triangle or names a vertex that is not there, a body shorter than its
/// header says) throws, saying which face or how short.
export class SkinPlyReader {
  /// expectedBytes: the Content-Length, when known (the buffer grows if more comes).
  constructor(expectedBytes = 0) {
    // A Content-Length is only a hint: what is allocated before any byte came is bounded.
    this.bytes = new Uint8Array(Math.min(Math.max(expectedBytes, 0), 1 << 28));
    this.filled = 0;
    this.layout = undefined;   // undefined: header not read yet; null: not laminad's
    this.at = 0;               // next byte to read
    this.vertex = 0;           // vertices read
    this.face = 0;             // faces read
  }

  push(chunk) {
    if (this.filled + chunk.length > this.bytes.length) {
      const grown = new Uint8Array(Math.max(this.filled + chunk.length, 2 * this.bytes.length));
      grown.set(this.bytes.subarray(0, this.filled));
      this.bytes = grown;
    }
    this.bytes.set(chunk, this.filled);
    this.filled += chunk.length;
    if (this.layout === undefined) this.readHeader();
    if (this.layout) this.readBody();
  }

  finish() {
    if (this.layout === undefined) this.layout = null;   // no end_header: not a file we read
    if (!this.layout) return null;
    const { vertices, faces } = this.layout;
    if (this.vertex < vertices || this.face < faces)
      throw new Error(`mesh: the PLY is shorter than its header says (${vertices} vertices and ${faces} faces declared, ` +
                      `${this.vertex} and ${this.face} received)`);
    return { position: this.position, index: this.index };
  }

  /// Every byte received, as an ArrayBuffer of its own.
  body() { return this.bytes.slice(0, this.filled).buffer; }

  readHeader() {
    const limit = Math.min(this.filled, HEADER_LIMIT);
    let end = -1;
    for (let i = 0; i + MARKER.length <= limit && end < 0; i++) {
      let k = 0;
      while (k < MARKER.length && this.bytes[i + k] === MARKER[k]) k++;
      if (k === MARKER.length) end = i + MARKER.length;
    }
    if (end < 0) {
      if (this.filled >= HEADER_LIMIT) this.layout = null;
      return;
    }
    this.layout = skinLayout(new TextDecoder().decode(this.bytes.subarray(0, end)));
    if (!this.layout) return;
    this.at = end;
    this.position = new Float32Array(this.layout.vertices * 3);
    this.index = new Uint32Array(this.layout.faces * 3);
  }

  readBody() {
    const { vertices, faces, stride } = this.layout;
    const bytes = this.bytes;
    const view = new DataView(bytes.buffer, 0, this.filled);
    let at = this.at;
    // Vertices: x y z are the first three floats of each.
    const ready = Math.min(vertices - this.vertex, Math.floor((this.filled - at) / stride));
    if (ready > 0 && stride === 12 && LITTLE_ENDIAN) {
      new Uint8Array(this.position.buffer, this.vertex * 12, ready * 12).set(bytes.subarray(at, at + ready * 12));
      at += ready * 12;
    } else {
      const position = this.position;
      for (let v = this.vertex; v < this.vertex + ready; v++, at += stride) {
        position[3 * v] = view.getFloat32(at, true);
        position[3 * v + 1] = view.getFloat32(at + 4, true);
        position[3 * v + 2] = view.getFloat32(at + 8, true);
      }
    }
    this.vertex += Math.max(ready, 0);
    // Faces, once every vertex is in: a count of 3, then three indices.
    if (this.vertex === vertices) {
      const index = this.index;
      const last = Math.min(faces, this.face + Math.floor((this.filled - at) / 13));
      for (let t = this.face; t < last; t++, at += 13) {
        if (bytes[at] !== 3) throw new Error(`mesh: face ${t} is not a triangle (${bytes[at]} vertices)`);
        for (let k = 0; k < 3; k++) {
          const i = view.getUint32(at + 1 + 4 * k, true);
          if (i >= vertices) throw new Error(`mesh: face ${t} names vertex ${i} of ${vertices}`);
          index[3 * t + k] = i;
        }
      }
      this.face = last;
    }
    this.at = at;
  }
}

/// { position, index } from a whole PLY in an ArrayBuffer, or null when the
/// file is not in laminad's layout (see SkinPlyReader).
export function readSkinPly(buffer) {
  const reader = new SkinPlyReader(buffer.byteLength);
  reader.push(new Uint8Array(buffer));
  return reader.finish();
}

/// GET the skin and read it while it downloads: what the page needs to draw
/// it, with the moments (ms since the epoch, comparable across the page and
/// a worker) its last byte arrived and it was read.
///   { status: 404 }                       no mesh yet
///   { status, revision, position, index } laminad's layout
///   { status, revision, body }            another layout: the page parses `body` with PLYLoader
/// A refusal (401/403) comes back as { status } too; other HTTP errors and
/// unreadable files throw with what went wrong.
///
/// The body is read from its stream, not with response.arrayBuffer(): in
/// chromium that alone took 2-3 times as long for a 3.8 MB skin (README,
/// live view), and the stream lets the reading overlap the download.
export async function fetchSkin(url, token) {
  const response = await fetch(url, { headers: { Authorization: `Bearer ${token}` }, cache: 'no-store' });
  if (response.status === 401 || response.status === 403 || response.status === 404) return { status: response.status };
  if (!response.ok) throw new Error(`mesh: HTTP ${response.status}`);
  const revision = Number(response.headers.get('X-Lamina-Revision'));
  const reader = new SkinPlyReader(Number(response.headers.get('Content-Length')) || 0);
  if (response.body && typeof response.body.getReader === 'function') {
    const stream = response.body.getReader();
    try {
      for (;;) {
        const { done, value } = await stream.read();
        if (done) break;
        reader.push(value);
      }
    } catch (error) {
      stream.cancel().catch(() => {});   // a broken file: the rest is not wanted
      throw error;
    }
  } else {
    reader.push(new Uint8Array(await response.arrayBuffer()));
  }
  const fetchedAt = performance.timeOrigin + performance.now();
  const skin = reader.finish();
  const parsedAt = performance.timeOrigin + performance.now();
  if (!skin) return { status: response.status, revision, body: reader.body(), fetchedAt, parsedAt };
  return { status: response.status, revision, position: skin.position, index: skin.index, fetchedAt, parsedAt };
}
