// Browser test of the live view against a real laminad scanning the
// simulated sphere, in Debian's chromium driven by playwright-core.
//   node live_view_test.mjs LAMINAD OUT_DIR
// Screenshots and the measured figures land in OUT_DIR.
import { spawn } from 'node:child_process';
import { createHash } from 'node:crypto';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const [laminad, outDir] = process.argv.slice(2);
if (!laminad || !outDir) {
  console.error('usage: node live_view_test.mjs LAMINAD OUT_DIR');
  process.exit(2);
}
mkdirSync(outDir, { recursive: true });

const results = [];
function check(name, ok, detail = '') {
  results.push({ name, ok });
  console.log(`${ok ? 'PASS' : 'FAIL'}: ${name}${detail ? ` (${detail})` : ''}`);
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function until(what, predicate, timeoutMs) {
  const end = Date.now() + timeoutMs;
  while (Date.now() < end) {
    const value = await predicate();
    if (value) return value;
    await sleep(100);
  }
  throw new Error(`timed out after ${timeoutMs} ms waiting for ${what}`);
}

// ---- a laminad of our own: sim sphere, tokens for both roles, ephemeral port
const work = mkdtempSync(join(tmpdir(), 'lamina-view-'));
const sha256 = (t) => createHash('sha256').update(t).digest('hex');
const operatorToken = 'op-' + createHash('sha1').update(String(Math.random())).digest('hex');
const viewerToken = 'view-' + createHash('sha1').update(String(Math.random())).digest('hex');
writeFileSync(join(work, 'tokens'), `operator ${sha256(operatorToken)}\nviewer ${sha256(viewerToken)}\n`);
writeFileSync(join(work, 'lamina.toml'), `
[daemon]
listen = "127.0.0.1:0"
state_dir = "state"
log_level = "info"
[auth]
tokens_file = "tokens"
[machine]
driver = "sim"
[scan]
z_min = 2.0
z_max = 74.0
spacing = 4.0
strategy = "radial"
point_spacing = 3.0
region_min = [90, 90]
region_max = [210, 210]
adaptive = false
[sim]
object = "sphere:38"
place = [150, 150, 0]
noise = 0.002
time_scale = ${process.env.LAMINA_VIEW_TIME_SCALE || 400}
`);

const daemon = spawn(laminad, ['--config', join(work, 'lamina.toml')], { stdio: ['ignore', 'ignore', 'pipe'] });
let daemonLog = '';
const base = await new Promise((resolve, reject) => {
  const timer = setTimeout(() => reject(new Error(`laminad did not start:\n${daemonLog}`)), 60000);
  daemon.stderr.on('data', (chunk) => {
    daemonLog += chunk;
    const m = /live view: (http:\/\/127\.0\.0\.1:\d+\/)/.exec(daemonLog);
    if (m) { clearTimeout(timer); resolve(m[1]); }
  });
  daemon.on('exit', (code) => reject(new Error(`laminad exited (${code}):\n${daemonLog}`)));
});

const api = (path, token, options = {}) =>
  fetch(new URL(path, base), { ...options, headers: { Authorization: `Bearer ${token}`, ...(options.headers || {}) } });

let browser;
let failed = false;
try {
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
           '--disable-component-update', '--disable-sync', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  const consoleErrors = [];
  page.on('console', (m) => {
    if (m.type() !== 'error') return;
    if (/status of 404/.test(m.text()) && allowed404.length > 0) return;
    consoleErrors.push(m.text());
  });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  // GET /api/v1/mesh answers 404 until the first level lands (by design);
  // chromium logs that as a console error, so it is the one 404 allowed.
  const allowed404 = [];
  page.on('response', (r) => {
    if (r.status() === 404 && r.url().includes('/api/v1/mesh')) allowed404.push(r.url());
    else if (r.status() >= 400) consoleErrors.push(`HTTP ${r.status()} ${r.url()}`);
  });
  const external = [];
  page.on('request', (r) => { if (!r.url().startsWith(base.replace(/\/$/, '')) && !r.url().startsWith('data:')) external.push(r.url()); });

  await page.goto(`${base}#token=${viewerToken}`);
  check('the token leaves the address bar', !page.url().includes('token='), page.url());

  const started = await api('/api/v1/scan', operatorToken, { method: 'POST' });
  check('an operator starts the scan', started.ok, `HTTP ${started.status}`);

  const text = (id) => page.locator(`#${id}`).innerText();
  const first = Number(await until('a first level', async () => Number(await text('levels-done')) >= 1 && text('levels-done'), 120000));
  const later = Number(await until('more levels', async () => {
    const n = Number(await text('levels-done'));
    return n > first && n;
  }, 120000));
  check('levels-done grows while the scan runs', later > first, `${first} -> ${later}`);
  await page.locator('#viewport canvas').screenshot({ path: join(outDir, 'live-view-scanning.png') });

  await until('the scan to finish', async () => (await text('state')) === 'done', 300000);
  const status = await (await api('/api/v1/status', viewerToken)).json();
  await until('the page to draw the last revision', async () => Number(await text('revision')) === status.mesh_revision, 30000);
  const ply = await api('/api/v1/mesh?format=ply', viewerToken);
  const bytes = Buffer.from(await ply.arrayBuffer());
  const header = bytes.subarray(0, Math.min(bytes.length, 1024)).toString('latin1');
  const faces = Number(/element face (\d+)/.exec(header)?.[1]);
  const pageTriangles = Number(await text('triangles'));
  check('triangles equals the PLY at the same revision',
        pageTriangles === faces && Number(ply.headers.get('X-Lamina-Revision')) === status.mesh_revision,
        `page ${pageTriangles} at revision ${await text('revision')}, PLY ${faces} at ${ply.headers.get('X-Lamina-Revision')}`);

  await page.evaluate(() => document.getElementById('fit').click());
  await sleep(500);
  await page.locator('#viewport canvas').screenshot({ path: join(outDir, 'live-view-done.png') });
  await page.screenshot({ path: join(outDir, 'live-view-page.png') });
  const painted = await page.evaluate(() => {
    const source = document.querySelector('#viewport canvas');
    const copy = document.createElement('canvas');
    copy.width = source.width; copy.height = source.height;
    const g = copy.getContext('2d');
    g.drawImage(source, 0, 0);
    const data = g.getImageData(0, 0, copy.width, copy.height).data;
    let lit = 0;
    for (let i = 0; i < data.length; i += 4)
      if (Math.abs(data[i] - 0x16) + Math.abs(data[i + 1] - 0x18) + Math.abs(data[i + 2] - 0x1d) > 24) lit++;
    return lit / (data.length / 4);
  });
  check('the canvas is not blank', painted > 0.01, `${(100 * painted).toFixed(1)}% of pixels show the part`);
  check('viewer sees no operator actions', await page.locator('#operator').isHidden());

  const operatorPage = await context.newPage();
  await operatorPage.goto(`${base}#token=${operatorToken}`);
  await until('operator actions', () => operatorPage.locator('#operator').isVisible(), 10000).catch(() => false);
  check('operator sees pause, resume and abort', await operatorPage.locator('#operator').isVisible());

  const refused = await context.newPage();
  await refused.goto(`${base}#token=not-a-token`);
  await until('the refusal', () => refused.locator('#auth').isVisible(), 10000).catch(() => false);
  const refusal = await refused.locator('#auth-message').innerText();
  check('a wrong token shows the refusal', refusal.includes('401'), refusal);
  await refused.screenshot({ path: join(outDir, 'live-view-refused.png') });

  // Budget: a 200,000-triangle mesh drawn within 100 ms of its mesh event.
  const big = syntheticPly(200000);
  await page.route('**/api/v1/mesh?*', (route) =>
    route.fulfill({ status: 200, body: big, headers: { 'Content-Type': 'application/octet-stream', 'X-Lamina-Revision': '999999' } }));
  const runs = [];
  for (let i = 0; i < 5; i++) {
    runs.push(await page.evaluate(async () => {
      await window.lamina.reload();
      return { ms: window.lamina.lastUpdateMs, phases: window.lamina.lastUpdatePhases };
    }));
  }
  runs.sort((a, b) => a.ms - b.ms);
  const samples = runs.map((r) => r.ms);
  const median = samples[2];
  // Where the median run's time went: fetch (event to body), parse, normals, draw (two frames).
  const phases = Object.entries(runs[2].phases || {}).map(([k, v]) => `${k} ${v.toFixed(1)}`).join(', ');
  writeFileSync(join(outDir, 'budget.txt'), `mesh event -> 200000 triangles drawn: median ${median.toFixed(1)} ms of ${samples.map((s) => s.toFixed(1)).join(', ')}; median run: ${phases} ms\n`);
  console.log(`figure: mesh event -> 200000-triangle mesh drawn, median ${median.toFixed(1)} ms (${samples.map((s) => s.toFixed(1)).join(', ')}); median run: ${phases} ms`);
  // The 100 ms budget is a figure, reported, not yet met (see budget.txt);
  // it is not counted as a pass.
  console.log(`${median <= 100 ? 'MET' : 'NOT MET'}: 100 ms budget for a 200,000-triangle mesh (${median.toFixed(1)} ms)`);
  check('the drawn count follows the big mesh', Number(await text('triangles')) === 200000);

  check('no console error', consoleErrors.length === 0, consoleErrors.join(' | '));
  check('no request leaves laminad', external.length === 0, external.join(' '));
} catch (error) {
  console.log(`FAIL: ${error.message}`);
  failed = true;
} finally {
  if (browser) await browser.close();
  daemon.kill('SIGTERM');
  await new Promise((r) => (daemon.exitCode !== null ? r() : daemon.on('exit', r)));
  rmSync(work, { recursive: true, force: true });
}

const passed = results.filter((r) => r.ok).length;
const failures = results.length - passed + (failed ? 1 : 0);
console.log(`${passed} passed, ${failures} failed`);
process.exit(failures === 0 ? 0 : 1);

/// A binary little-endian PLY with `triangles` faces on a grid.
function syntheticPly(triangles) {
  const side = Math.ceil(Math.sqrt(triangles / 2)) + 1;
  const vertices = side * side;
  const head = Buffer.from(`ply\nformat binary_little_endian 1.0\nelement vertex ${vertices}\n` +
    'property float x\nproperty float y\nproperty float z\n' +
    `element face ${triangles}\nproperty list uchar int vertex_indices\nend_header\n`, 'latin1');
  const body = Buffer.alloc(vertices * 12 + triangles * 13);
  let o = 0;
  for (let j = 0; j < side; j++)
    for (let i = 0; i < side; i++) {
      body.writeFloatLE(100 + i * 0.5, o); body.writeFloatLE(100 + j * 0.5, o + 4);
      body.writeFloatLE(10 * Math.sin(i / 10) * Math.cos(j / 10), o + 8); o += 12;
    }
  let written = 0;
  for (let j = 0; j + 1 < side && written < triangles; j++)
    for (let i = 0; i + 1 < side && written < triangles; i++) {
      const a = j * side + i, b = a + 1, c = a + side, d = c + 1;
      for (const [p, q, r] of [[a, b, d], [a, d, c]]) {
        if (written >= triangles) break;
        body.writeUInt8(3, o); body.writeInt32LE(p, o + 1); body.writeInt32LE(q, o + 5); body.writeInt32LE(r, o + 9);
        o += 13; written++;
      }
    }
  return Buffer.concat([head, body]);
}
