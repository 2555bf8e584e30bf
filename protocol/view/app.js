// Lamina live view: follows a scan from GET /api/v1/* and the /api/v1/events
// WebSocket, and draws the growing skin with three.js (served by laminad
// itself under /view/three/, never from a CDN).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { PLYLoader } from 'three/addons/loaders/PLYLoader.js';
import { fetchSkin } from './ply.js';
import { machineTime } from './format.js';
import { CONTROLS, controlsFor } from './controls.js';

const $ = (id) => document.getElementById(id);
const TOKEN_KEY = 'lamina.token';

// What a test (or a curious user) can read: window.lamina.
const view = {
  revision: 0,          // revision of the mesh drawn
  triangles: 0,         // triangles of the mesh drawn
  lastSeq: 0,           // last event sequence number seen
  missedEvents: 0,      // events the stream skipped (then everything is fetched again)
  stylus: null,         // [x, y, z] of the stylus shown, mm, once the status gives it
  role: null,           // 'viewer' | 'operator' once known
  lastUpdateMs: null,   // mesh event -> the GPU finished the frame that draws the new mesh, ms
  lastUpdatePhases: null,  // where lastUpdateMs went (see loadMesh)
  meshLoads: 0,
  frames: 0,            // frames drawn
  drawn: Promise.resolve(),  // settles when the last timed update is drawn
};
window.lamina = view;
/// Fetch and draw the mesh now, timing it like a mesh event (used by the browser test).
view.reload = async () => { meshEventAt = performance.now(); await loadMesh(); await view.drawn; };
/// Draw the scene again, unchanged: ms until the GPU finished that frame,
/// the wait for the next animation frame included (the browser test's cost
/// of one frame of a mesh already uploaded).
view.redraw = async () => { const from = performance.now(); return (await whenDrawn()) - from; };

// ---- token: from the URL fragment (never sent to the server), kept for this tab only
function takeToken() {
  const match = /(?:^#|&)token=([^&]*)/.exec(location.hash);
  if (match) {
    sessionStorage.setItem(TOKEN_KEY, decodeURIComponent(match[1]));
    history.replaceState(null, '', location.pathname + location.search);
  }
  return sessionStorage.getItem(TOKEN_KEY);
}
let token = takeToken();

function api(path, options = {}) {
  const headers = Object.assign({}, options.headers || {}, { Authorization: `Bearer ${token}` });
  return fetch(path, Object.assign({}, options, { headers, cache: 'no-store' }));
}

class Refused extends Error {
  constructor(status) {
    super(status === 401 ? 'The token was refused (401 Unauthorized).'
                         : 'This token may not do that (403 Forbidden).');
    this.status = status;
  }
}
async function apiJson(path, options) {
  const response = await api(path, options);
  if (response.status === 401 || response.status === 403) throw new Refused(response.status);
  if (!response.ok) throw new Error(`${path}: HTTP ${response.status}`);
  return response.json();
}

// ---- messages panel
function message(text, kind = 'info') {
  const item = document.createElement('li');
  item.className = kind;
  item.textContent = `${new Date().toLocaleTimeString()} ${text}`;
  const list = $('messages');
  list.prepend(item);
  while (list.children.length > 200) list.lastChild.remove();
}

function showAuth(text) {
  $('auth').hidden = false;
  $('auth-message').textContent = text;
  $('auth-message').className = 'refused';
}

// ---- 3D scene: machine Z is up
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x16181d);
const camera = new THREE.PerspectiveCamera(40, 1, 0.1, 10000);
camera.up.set(0, 0, 1);
camera.position.set(250, -250, 200);
// No MSAA: on a software rasterizer (SwiftShader, llvmpipe) and on tablet GPUs
// it multiplied the cost of a 200,000-triangle frame by 2-3 (README, live
// view). High-DPI screens (pixel ratio up to 2) keep edges fine without it.
// No preserveDrawingBuffer either: it costs a copy of every frame.
const renderer = new THREE.WebGLRenderer({ antialias: false, powerPreference: 'high-performance' });
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
$('viewport').prepend(renderer.domElement);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = true;
controls.screenSpacePanning = true;

// The skin's shading: one light at the eye, so the shape always reads, on
// flat facets whose normal the fragment shader takes from the screen-space
// derivatives of its position. No vertex normals to compute, upload or
// fetch, and a fraction of MeshStandardMaterial's per-pixel cost (README,
// live view). The facets are the mesh's real triangles. The inside of an
// open skin (seen from above while the scan runs) is tinted darker.
const skinMaterial = new THREE.ShaderMaterial({
  side: THREE.DoubleSide,
  uniforms: { colour: { value: new THREE.Color(0xb8c4d6) }, inside: { value: new THREE.Color(0x8a7560) } },
  vertexShader: `
    varying vec3 viewPosition;
    void main() {
      vec4 p = modelViewMatrix * vec4(position, 1.0);
      viewPosition = p.xyz;
      gl_Position = projectionMatrix * p;
    }`,
  fragmentShader: `
    uniform vec3 colour;
    uniform vec3 inside;
    varying vec3 viewPosition;
    void main() {
      vec3 normal = normalize(cross(dFdx(viewPosition), dFdy(viewPosition)));
      float light = 0.25 + 0.75 * abs(dot(normal, normalize(viewPosition)));
      gl_FragColor = vec4((gl_FrontFacing ? colour : inside) * light, 1.0);
      #include <colorspace_fragment>
    }`,
});
const skin = new THREE.Mesh(new THREE.BufferGeometry(), skinMaterial);
scene.add(skin);
// Every contour of every level in one LineSegments (one draw call), coloured per vertex.
const contours = new THREE.LineSegments(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ vertexColors: true }));
scene.add(contours);
const stylus = new THREE.Mesh(new THREE.SphereGeometry(1.5, 16, 12),
                              new THREE.MeshBasicMaterial({ color: 0xff4081 }));
stylus.visible = false;
scene.add(stylus);
let fitted = false;
// Drawn only when something changed (the camera, the skin, the contours,
// the stylus, the size): a frame of a 200,000-triangle skin is costly on a
// tablet or a software renderer, and an idle page should cost nothing.
let dirty = true;
function invalidate() { dirty = true; }

function resize() {
  const box = $('viewport').getBoundingClientRect();
  renderer.setSize(box.width, box.height, false);
  camera.aspect = box.width / Math.max(box.height, 1);
  camera.updateProjectionMatrix();
  invalidate();
}
window.addEventListener('resize', resize);
resize();

function fit() {
  const box = new THREE.Box3();
  if (skin.geometry.getAttribute('position')) box.expandByObject(skin);
  if (contours.geometry.getAttribute('position')) box.expandByObject(contours);
  if (box.isEmpty()) return false;
  const sphere = box.getBoundingSphere(new THREE.Sphere());
  const distance = sphere.radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2));
  const direction = new THREE.Vector3(1, -1, 0.8).normalize();
  controls.target.copy(sphere.center);
  camera.position.copy(sphere.center).addScaledVector(direction, distance);
  camera.near = distance / 100;
  camera.far = distance * 100;
  camera.updateProjectionMatrix();
  invalidate();
  return true;
}
$('fit').addEventListener('click', fit);

// Compile the programs now, not in the frame that first draws a skin.
renderer.compile(scene, camera);

// whenDrawn(): a promise of the moment (performance.now()) the GPU has
// finished the next frame, told by a WebGL2 fence polled from timers, so
// the main thread never waits on the GPU.
let drawnWaiters = [];
function whenDrawn() {
  invalidate();
  return new Promise((resolve) => drawnWaiters.push(resolve));
}
function signalWhenFinished(waiters) {
  const gl = renderer.getContext();
  const fence = gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0);
  const done = () => { const at = performance.now(); for (const resolve of waiters) resolve(at); };
  if (!fence) { done(); return; }   // context lost: nothing will be drawn
  gl.flush();
  const poll = () => {
    if (gl.getSyncParameter(fence, gl.SYNC_STATUS) !== gl.SIGNALED) { setTimeout(poll, 1); return; }
    gl.deleteSync(fence);
    done();
  };
  poll();
}

renderer.setAnimationLoop(() => {
  const moved = controls.update();  // true while the camera moves (damping included)
  if (!moved && !dirty) return;
  dirty = false;
  renderer.render(scene, camera);
  view.frames += 1;
  if (drawnWaiters.length > 0) signalWhenFinished(drawnWaiters.splice(0));
});

// ---- status
function renderStatus(status) {
  $('state').textContent = status.state;
  $('levels-done').textContent = String(status.levels_done ?? 0);
  $('levels-planned').textContent = String(status.levels_planned ?? 0);
  $('hits').textContent = String(status.hits ?? 0);
  $('elapsed').textContent = machineTime(status.machine_time_s);
  $('remaining').textContent = machineTime(status.remaining_machine_time_s);
  // What the machine time is made of (DESIGN.md 4.10), on hover.
  const probing = status.probing;
  if (probing && typeof probing.floor_s === 'number') {
    $('elapsed').title = `floor ${machineTime(probing.floor_s)} (${probing.touches} touches, ${probing.misses} misses)` +
      (probing.refused_moves ? `; ${probing.refused_moves} moves refused` : '');
    $('remaining').title = 'estimated from the levels so far and the part\'s profile from the fence survey';
  }
  const planned = status.levels_planned || 0;
  const percent = planned > 0 ? Math.min(100, (100 * (status.levels_done || 0)) / planned) : 0;
  $('progress').firstElementChild.style.width = `${percent}%`;
  $('progress').setAttribute('aria-valuenow', String(Math.round(percent)));
  view.state = status.state;
  showControls(status.state);
  const position = status.device_position;
  if (Array.isArray(position) && position.length === 3 && String(position) !== String(view.stylus)) {
    stylus.position.set(position[0], position[1], position[2]);
    stylus.visible = true;
    view.stylus = position.slice();
    invalidate();
  }
  if (status.mesh_revision && status.mesh_revision !== view.revision) loadMesh();
}
async function refreshStatus() {
  renderStatus(await apiJson('/api/v1/status'));
}
// The status carries the stylus position (no event does): polled every
// 0.5 s while the machine moves, so the stylus is seen moving, and every
// 2 s otherwise, for the numbers.
const MOVING_STATES = ['homing', 'scanning'];
function pollStatus() {
  setTimeout(async () => {
    await refreshStatus().catch(onError);
    pollStatus();
  }, MOVING_STATES.includes(view.state) ? 500 : 2000);
}

// ---- mesh: fetched again only when its revision changes, fetched and read
// in a worker (mesh_worker.js); on the page itself only if the worker fails.
const MESH_URL = new URL('/api/v1/mesh?format=ply', location.href).href;
let meshWorker = null;
const workerRequests = new Map();
let nextRequest = 1;
try {
  meshWorker = new Worker(new URL('./mesh_worker.js', import.meta.url), { type: 'module' });
  meshWorker.onmessage = ({ data }) => {
    const request = workerRequests.get(data.id);
    if (!request) return;
    workerRequests.delete(data.id);
    if (data.error) request.reject(new Error(data.error));
    else request.resolve(data.result);
  };
  meshWorker.onerror = (event) => {
    event.preventDefault();
    message('the mesh worker failed; meshes are read on the page', 'warning');
    meshWorker.terminate();
    meshWorker = null;
    for (const request of workerRequests.values()) fetchSkin(MESH_URL, token).then(request.resolve, request.reject);
    workerRequests.clear();
  };
} catch (error) {
  meshWorker = null;
}
function fetchSkinOffThePage() {
  if (!meshWorker) return fetchSkin(MESH_URL, token);
  return new Promise((resolve, reject) => {
    const id = nextRequest++;
    workerRequests.set(id, { resolve, reject });
    meshWorker.postMessage({ id, url: MESH_URL, token });
  });
}

let meshLoading = null;
let meshAgain = false;
let meshEventAt = null;
const loader = new PLYLoader();
function loadMesh() {
  if (meshLoading) { meshAgain = true; return meshLoading; }
  meshLoading = (async () => {
    try {
      const result = await fetchSkinOffThePage();
      if (result.status === 401 || result.status === 403) throw new Refused(result.status);
      if (result.status === 404) return;   // no mesh yet
      const received = performance.now();
      let geometry;
      if (result.position) {
        geometry = new THREE.BufferGeometry();
        geometry.setAttribute('position', new THREE.BufferAttribute(result.position, 3));
        geometry.setIndex(new THREE.BufferAttribute(result.index, 1));
      } else {
        geometry = loader.parse(result.body);   // not laminad's layout: three's reader, on the page
      }
      skin.geometry.dispose();
      skin.geometry = geometry;
      view.triangles = geometry.index ? geometry.index.count / 3 : geometry.getAttribute('position').count / 3;
      view.revision = result.revision;
      view.meshLoads += 1;
      $('triangles').textContent = String(view.triangles);
      $('revision').textContent = String(result.revision);
      const shown = performance.now();
      const drawn = whenDrawn();
      if (meshEventAt !== null) {
        // Phases, ms: fetch = event to body received (in the worker), parse =
        // body read into typed arrays, handover = worker to page, page =
        // geometry swapped and the numbers set, draw = until the GPU finished
        // the frame that draws the new mesh (upload included).
        const eventAt = meshEventAt;
        const eventEpoch = performance.timeOrigin + eventAt;
        meshEventAt = null;
        const phases = { fetch: result.fetchedAt - eventEpoch, parse: result.parsedAt - result.fetchedAt,
          handover: received - (result.parsedAt - performance.timeOrigin), page: shown - received };
        view.lastNumbersMs = shown - eventAt;
        view.drawn = drawn.then((at) => {
          view.lastUpdateMs = at - eventAt;
          view.lastUpdatePhases = { ...phases, draw: at - shown };
        });
      }
      if (!fitted) fitted = fit();
    } finally {
      meshLoading = null;
      if (meshAgain) { meshAgain = false; loadMesh(); }
    }
  })().catch(onError);
  return meshLoading;
}

// ---- levels: contours coloured by the transition of the slab above
const TRANSITION_COLOURS = {
  tube: 0x4caf50, birth: 0x2196f3, death: 0x2196f3, branch: 0xff9800, merge: 0xff9800,
  'croissant-donut': 0x9c27b0, croissant_donut: 0x9c27b0, ambiguous: 0xf44336, none: 0x9e9e9e,
};
function levelColour(level) {
  const above = level.transition_above;
  if (level.refined) return 0xffeb3b;
  if (!above) return TRANSITION_COLOURS.none;
  if (above.ambiguous) return TRANSITION_COLOURS.ambiguous;
  const kinds = above.kinds || [];
  for (const k of ['croissant-donut', 'croissant_donut', 'branch', 'merge', 'birth', 'death', 'tube'])
    if (kinds.includes(k)) return TRANSITION_COLOURS[k];
  return TRANSITION_COLOURS.none;
}
let levelsTimer = null;
function refreshLevelsSoon() {
  clearTimeout(levelsTimer);
  levelsTimer = setTimeout(() => refreshLevels().catch(onError), 150);
}
async function refreshLevels() {
  const levels = await apiJson('/api/v1/levels');
  // Each closed contour as its segments, all levels in one geometry.
  const positions = [];
  const colours = [];
  const colour = new THREE.Color();
  for (const level of levels) {
    colour.setHex(levelColour(level));
    for (const contour of level.contours || []) {
      const points = contour.points || contour;
      if (!Array.isArray(points) || points.length < 2) continue;
      for (let i = 0; i < points.length; i++) {
        const a = points[i];
        const b = points[(i + 1) % points.length];
        positions.push(a[0], a[1], level.z, b[0], b[1], level.z);
        colours.push(colour.r, colour.g, colour.b, colour.r, colour.g, colour.b);
      }
    }
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(positions, 3));
  geometry.setAttribute('color', new THREE.Float32BufferAttribute(colours, 3));
  contours.geometry.dispose();
  contours.geometry = geometry;
  invalidate();
  if (!fitted) fitted = fit();
}

// ---- events: WebSocket, resumed with ?since=N after a drop
let socket = null;
let backoffMs = 500;
function connectEvents() {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  const since = view.lastSeq > 0 ? `?since=${view.lastSeq}` : '';
  // Browsers cannot set Authorization on a WebSocket: the token travels in
  // Sec-WebSocket-Protocol as "bearer.<token>" beside "lamina.events.v1".
  socket = new WebSocket(`${scheme}://${location.host}/api/v1/events${since}`,
                         ['lamina.events.v1', `bearer.${token}`]);
  socket.onopen = () => { backoffMs = 500; };
  socket.onmessage = (event) => onEvent(JSON.parse(event.data));
  socket.onclose = (event) => {
    socket = null;
    if (event.code === 4401 || event.code === 4403) { showAuth('The token was refused by the event stream.'); return; }
    setTimeout(connectEvents, backoffMs);
    backoffMs = Math.min(backoffMs * 2, 10000);
  };
}
function onEvent(event) {
  if (event.type === 'resync') {
    // What was missed is no longer in laminad's history: fetch everything
    // again and follow from its latest event.
    if (Number.isSafeInteger(event.latest)) view.lastSeq = event.latest;
    refreshAll().catch(onError);
    return;
  }
  if (typeof event.seq === 'number') {
    if (event.seq <= view.lastSeq) return;   // seen already
    // One stream numbers its events without gaps, and a reconnect with
    // ?since=N starts at N+1 (or is a resync). A gap means events were lost
    // on the way: the page fetches everything again rather than show a
    // scan that is not the daemon's.
    if (view.lastSeq > 0 && event.seq > view.lastSeq + 1) {
      view.missedEvents += event.seq - view.lastSeq - 1;
      message(`events ${view.lastSeq + 1} to ${event.seq - 1} were missed; reloading the scan`, 'warning');
      refreshAll().catch(onError);
    }
    view.lastSeq = event.seq;
  }
  switch (event.type) {
    case 'state': $('state').textContent = event.state; showControls(event.state); refreshStatus().catch(onError); break;
    case 'level_started': if (event.z !== undefined) message(`level z=${Number(event.z).toFixed(3)} started`); break;
    case 'level_done': refreshStatus().catch(onError); refreshLevelsSoon(); break;
    case 'slab': refreshLevelsSoon(); break;
    case 'mesh':
      if (event.revision !== view.revision) { meshEventAt = performance.now(); loadMesh(); }
      break;
    case 'refine': message(`refining: ${event.reason || `level z=${event.z}`}`, 'warning'); refreshLevelsSoon(); break;
    case 'warning': message(event.message || JSON.stringify(event), 'warning'); break;
    case 'fault': message(`fault: ${event.reason || event.message || ''}`, 'fault'); refreshStatus().catch(onError); break;
    default: break;
  }
}

// ---- operator actions: shown only for an operator token, each enabled only
// in the states where laminad accepts it (controls.js)
function showControls(state) {
  const enabled = controlsFor(state);
  for (const name of CONTROLS) $(name).disabled = !enabled[name];
}
async function post(path) {
  const response = await api(path, { method: 'POST' });
  if (!response.ok) {
    const body = await response.json().catch(() => ({}));
    message(`${path}: ${response.status} ${body.error || body.message || ''}`, 'fault');
  }
  await refreshStatus().catch(onError);
}
// POST /api/v1/scan with no body: the configured plan.
$('start').addEventListener('click', () => {
  if (confirm('Start a scan with the configured plan? The machine will move.')) post('/api/v1/scan');
});
$('pause').addEventListener('click', () => post('/api/v1/scan/pause'));
$('resume').addEventListener('click', () => post('/api/v1/scan/resume'));
$('abort').addEventListener('click', () => {
  if (confirm('Abort the scan? The machine stops; the data taken so far is kept.')) post('/api/v1/scan/abort');
});

function onError(error) {
  if (error instanceof Refused) {
    showAuth(error.message);
    return;
  }
  message(String(error.message || error), 'fault');
}

async function refreshAll() {
  await refreshStatus();   // fetches the mesh too, once there is one (revision > 0)
  await refreshLevels();
}

let following = false;   // events and status polling run once per page
async function start() {
  if (!token) { showAuth('A token is needed to follow the scan.'); return; }
  try {
    await refreshAll();
  } catch (error) { onError(error); return; }
  $('auth').hidden = true;
  try {
    const me = await apiJson('/api/v1/whoami');
    view.role = me.role;
  } catch (error) { view.role = 'viewer'; }
  $('operator').hidden = view.role !== 'operator';
  if (!following) {
    following = true;
    connectEvents();
    pollStatus();
  }
}

$('token-form').addEventListener('submit', (event) => {
  event.preventDefault();
  token = $('token-input').value.trim();
  sessionStorage.setItem(TOKEN_KEY, token);
  $('token-input').value = '';
  start();
});

start();
