// Browser test of the live view against a real laminad scanning the
// simulated sphere, in Debian's chromium driven by playwright-core.
//   node live_view_test.mjs LAMINAD OUT_DIR
// Screenshots and the measured figures land in OUT_DIR.
//
// The page is loaded through a small HTTP proxy in front of laminad (every
// request and the WebSocket pass through unchanged), so that for the
// 200,000-triangle budget run the big mesh comes over real loopback HTTP
// like laminad's own, not through Playwright's request interception (which
// alone took 0.3-1.4 s to hand over 3.4 MB).
import { spawn } from 'node:child_process';
import { createHash } from 'node:crypto';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';
import puppeteer from 'puppeteer-core';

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
  // Up to 180 s: under ASan, making the sim's sphere (327,680 triangles) costs
  // ~17 s of CPU before laminad says a word, and a loaded machine stretches
  // that past a minute of wall time (e2e_lib.sh waits 240 s for lamina-sim).
  const timer = setTimeout(() => reject(new Error(`laminad did not start:\n${daemonLog}`)), 180000);
  daemon.stderr.on('data', (chunk) => {
    daemonLog += chunk;
    const m = /live view: (http:\/\/127\.0\.0\.1:\d+\/)/.exec(daemonLog);
    if (m) { clearTimeout(timer); resolve(m[1]); }
  });
  daemon.on('exit', (code) => reject(new Error(`laminad exited (${code}):\n${daemonLog}`)));
});

const api = (path, token, options = {}) =>
  fetch(new URL(path, base), { ...options, headers: { Authorization: `Bearer ${token}`, ...(options.headers || {}) } });

// ---- the proxy the browser talks to (proxy.mjs, a process of its own so
// that this script's work does not delay what it serves).
const BIG_REVISION = 999999;
const proxy = spawn(process.execPath, [join(dirname(fileURLToPath(import.meta.url)), 'proxy.mjs'), base, String(BIG_REVISION)],
                    { stdio: ['ignore', 'pipe', 'inherit'] });
const pageBase = await new Promise((resolve, reject) => {
  let out = '';
  proxy.stdout.on('data', (chunk) => {
    out += chunk;
    const m = /^proxy: (http:\/\/127\.0\.0\.1:\d+\/)/m.exec(out);
    if (m) resolve(m[1]);
  });
  proxy.on('exit', (code) => reject(new Error(`the proxy exited (${code})`)));
});
/// From now on the proxy answers GET /api/v1/mesh with `ply` (null: laminad's again).
const serveBigMesh = (ply) => fetch(new URL('/__proxy/big-mesh', pageBase), { method: ply ? 'PUT' : 'DELETE', body: ply || undefined });

// Share of a screenshot's pixels that differ from the page background (#16181d),
// and share of pixels that differ between two screenshots; decoded by the page.
async function litShare(page, png) {
  return page.evaluate(async (b64) => {
    const image = new Image();
    image.src = `data:image/png;base64,${b64}`;
    await image.decode();
    const canvas = document.createElement('canvas');
    canvas.width = image.width; canvas.height = image.height;
    const g = canvas.getContext('2d');
    g.drawImage(image, 0, 0);
    const data = g.getImageData(0, 0, canvas.width, canvas.height).data;
    let lit = 0;
    for (let i = 0; i < data.length; i += 4)
      if (Math.abs(data[i] - 0x16) + Math.abs(data[i + 1] - 0x18) + Math.abs(data[i + 2] - 0x1d) > 24) lit++;
    return lit / (data.length / 4);
  }, png.toString('base64'));
}
async function changedShare(page, before, after) {
  return page.evaluate(async ([a, b]) => {
    const pixels = async (b64) => {
      const image = new Image();
      image.src = `data:image/png;base64,${b64}`;
      await image.decode();
      const canvas = document.createElement('canvas');
      canvas.width = image.width; canvas.height = image.height;
      const g = canvas.getContext('2d');
      g.drawImage(image, 0, 0);
      return g.getImageData(0, 0, canvas.width, canvas.height).data;
    };
    const [p, q] = [await pixels(a), await pixels(b)];
    if (p.length !== q.length) return 1;
    let changed = 0;
    for (let i = 0; i < p.length; i += 4)
      if (Math.abs(p[i] - q[i]) + Math.abs(p[i + 1] - q[i + 1]) + Math.abs(p[i + 2] - q[i + 2]) > 24) changed++;
    return changed / (p.length / 4);
  }, [before.toString('base64'), after.toString('base64')]);
}

let browser;
let failed = false;
try {
  // No --disable-gpu: with it chromium composites in software and reads
  // every WebGL frame back on the page's main thread (GLES2::ReadPixels in
  // the frame's Commit, 160-660 ms for a 200,000-triangle frame in a trace),
  // which no real browser does. Without it the compositor runs in the GPU
  // process, here on SwiftShader too: still no GPU.
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking',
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
  page.on('request', (r) => { if (!r.url().startsWith(pageBase.replace(/\/$/, '')) && !r.url().startsWith('data:')) external.push(r.url()); });

  await page.goto(`${pageBase}#token=${viewerToken}`);
  check('the token leaves the address bar', !page.url().includes('token='), page.url());
  const text = (id) => page.locator(`#${id}`).innerText();

  // ---- the operator's controls, clicked in the page: each enabled only in
  // the states where laminad accepts it (protocol/view/controls.js), hidden
  // from a viewer.
  let answerConfirm = true;
  const confirms = [];
  const openOperatorPage = async () => {
    const opened = await context.newPage();
    opened.on('pageerror', (e) => consoleErrors.push(`operator page: ${e}`));
    opened.on('dialog', (dialog) => {
      confirms.push(dialog.message());
      return answerConfirm ? dialog.accept() : dialog.dismiss();
    });
    await opened.goto(`${pageBase}#token=${operatorToken}`);
    await until('operator actions', () => opened.locator('#operator').isVisible(), 10000).catch(() => false);
    return opened;
  };
  let operatorPage = await openOperatorPage();
  const opState = () => operatorPage.locator('#state').innerText();
  const controls = () => operatorPage.evaluate(() => Object.fromEntries(
    ['start', 'pause', 'resume', 'abort'].map((id) => [id, !document.getElementById(id).disabled])));
  const enabledNames = async () => Object.entries(await controls()).filter(([, on]) => on).map(([id]) => id).join(' ') || 'none';
  // The controls follow the status and the state events within a poll.
  const controlsIn = async (state, expected, timeoutMs = 20000) => {
    await until(`the operator page to show ${state}`, async () => (await opState()) === state, timeoutMs);
    return until(`the controls of ${state}`, async () => (await enabledNames()) === expected, 5000).catch(() => false);
  };
  const status = async () => (await api('/api/v1/status', viewerToken)).json();
  check('operator, no scan yet: only Start is enabled', await controlsIn('idle', 'start'), await enabledNames());
  check('viewer, no scan yet: no operator controls', await page.locator('#operator').isHidden());

  answerConfirm = false;
  await operatorPage.click('#start');
  await sleep(1000);
  const untouched = await status();
  check('Start asks first, and a "no" starts nothing', confirms.length === 1 && untouched.state === 'idle' && !untouched.scan_id,
        `asked ${JSON.stringify(confirms[0])}; state ${untouched.state}`);
  answerConfirm = true;

  // A first scan, started and aborted from the page.
  await operatorPage.click('#start');
  check('operator, scanning: Pause and Abort, not Start or Resume', await controlsIn('scanning', 'pause abort'), await enabledNames());
  await operatorPage.click('#abort');
  check('operator, aborted: only Start', await controlsIn('aborted', 'start'), await enabledNames());
  check('Abort asks first', confirms.length === 3 && /Abort/.test(confirms[2]), JSON.stringify(confirms[2]));

  // The scan the rest of this test follows, started from the page; paused
  // and resumed there while it scans.
  const abortedId = (await status()).scan_id;
  await operatorPage.click('#start');
  await until('the second scan to scan', async () => {
    const now = await status();
    return now.scan_id !== abortedId && now.state === 'scanning';
  }, 60000);
  check('operator, scanning: Pause and Abort (Resume disabled)', await controlsIn('scanning', 'pause abort'), await enabledNames());
  check('viewer, scanning: no operator controls', await page.locator('#operator').isHidden());
  await operatorPage.click('#pause');
  check('operator, paused: Resume and Abort', await controlsIn('paused', 'resume abort'), await enabledNames());
  const pausedHits = (await status()).hits;
  await sleep(1000);
  const stillPaused = await status();
  check('a paused scan takes no hits', stillPaused.state === 'paused' && stillPaused.hits === pausedHits,
        `${pausedHits} then ${stillPaused.hits} hits, ${stillPaused.state}`);
  await operatorPage.click('#resume');
  check('operator, resumed: Pause and Abort again', await controlsIn('scanning', 'pause abort'), await enabledNames());
  // One event stream from here on (the viewer's): the reconnect checks below cut every stream.
  await operatorPage.close();

  const first = Number(await until('a first level', async () => Number(await text('levels-done')) >= 1 && text('levels-done'), 120000));
  const later = Number(await until('more levels', async () => {
    const n = Number(await text('levels-done'));
    return n > first && n;
  }, 120000));
  check('levels-done grows while the scan runs', later > first, `${first} -> ${later}`);
  await page.locator('#viewport canvas').screenshot({ path: join(outDir, 'live-view-scanning.png') });

  // The stylus, shown where the status says it is, moves while the scan runs.
  const stylusAt = () => page.evaluate(() => window.lamina.stylus);
  const firstStylus = await until('the stylus to be shown', stylusAt, 10000).catch(() => null);
  const movedStylus = firstStylus && await until('the stylus to move', async () => {
    const now = await stylusAt();
    return now && String(now) !== String(firstStylus) && now;
  }, 10000).catch(() => null);
  // Within the scan's region (90..210 mm in x and y), at most a clearance height over the part.
  const inRegion = (p) => p && p[0] >= 90 - 5 && p[0] <= 210 + 5 && p[1] >= 90 - 5 && p[1] <= 210 + 5 && p[2] >= 0 && p[2] <= 200;
  check('the stylus is shown and moves while the scan runs', inRegion(firstStylus) && inRegion(movedStylus),
        `${JSON.stringify(firstStylus)} then ${JSON.stringify(movedStylus)}`);

  // ---- the event stream cut mid-scan (both TCP connections, no close
  // frame): the page reconnects with ?since=N, N the last event it saw, and
  // follows on with no event missed.
  const proxyJson = async (path, options) => (await fetch(new URL(path, pageBase), options)).json();
  const upgradesBefore = (await proxyJson('/__proxy/upgrades')).length;
  const seqBefore = await page.evaluate(() => window.lamina.lastSeq);
  const { dropped } = await proxyJson('/__proxy/drop-events', { method: 'POST' });
  const reconnect = await until('the page to reconnect its event stream',
                                async () => (await proxyJson('/__proxy/upgrades'))[upgradesBefore], 20000);
  const since = Number(new URL(reconnect, pageBase).searchParams.get('since'));
  check('a dropped event stream is resumed with ?since=N', dropped === 1 && since > 0 && since >= seqBefore,
        `${dropped} stream dropped; last event seen before the drop ${seqBefore}; reconnected to ${reconnect}`);
  const seqAfter = await until('an event after the reconnect', async () => {
    const seq = await page.evaluate(() => window.lamina.lastSeq);
    return seq > since && seq;
  }, 120000);
  const missed = await page.evaluate(() => window.lamina.missedEvents);
  check('after the reconnect events follow on, none missed', missed === 0 && seqAfter > since,
        `events ${since + 1}..${seqAfter} received, ${missed} missed`);
  // Cut again, and this time the new stream loses its first 2 events on the
  // way: the page must see the gap, say so and fetch the scan again.
  await proxyJson('/__proxy/drop-events?lose=2', { method: 'POST' });
  const seen = await until('the page to see the gap', async () => (await page.evaluate(() => window.lamina.missedEvents)) || 0, 120000)
    .catch(() => 0);
  const warned = await page.locator('#messages').innerText();
  check('events lost on the way are noticed and the scan fetched again', seen === 2 && /were missed; reloading the scan/.test(warned),
        `${seen} missed; messages: ${warned.split('\n').find((l) => /missed/.test(l)) || 'no warning'}`);

  await until('the scan to finish', async () => (await text('state')) === 'done', 300000);
  const finished = await status();
  await until('the page to draw the last revision', async () => Number(await text('revision')) === finished.mesh_revision, 30000);
  const ply = await api('/api/v1/mesh?format=ply', viewerToken);
  const bytes = Buffer.from(await ply.arrayBuffer());
  const header = bytes.subarray(0, Math.min(bytes.length, 1024)).toString('latin1');
  const faces = Number(/element face (\d+)/.exec(header)?.[1]);
  const pageTriangles = Number(await text('triangles'));
  check('triangles equals the PLY at the same revision',
        pageTriangles === faces && Number(ply.headers.get('X-Lamina-Revision')) === finished.mesh_revision,
        `page ${pageTriangles} at revision ${await text('revision')}, PLY ${faces} at ${ply.headers.get('X-Lamina-Revision')}`);

  await page.evaluate(() => document.getElementById('fit').click());
  await sleep(500);
  const doneShot = await page.locator('#viewport canvas').screenshot({ path: join(outDir, 'live-view-done.png') });
  await page.screenshot({ path: join(outDir, 'live-view-page.png') });
  // What the screen shows (the screenshot), not a read-back of the WebGL buffer.
  const painted = await litShare(page, doneShot);
  check('the canvas is not blank', painted > 0.01, `${(100 * painted).toFixed(1)}% of pixels show the part`);
  check('viewer, done: no operator controls', await page.locator('#operator').isHidden());
  operatorPage = await openOperatorPage();
  check('operator, done: only Start', await controlsIn('done', 'start'), await enabledNames());

  const refused = await context.newPage();
  await refused.goto(`${pageBase}#token=not-a-token`);
  await until('the refusal', () => refused.locator('#auth').isVisible(), 10000).catch(() => false);
  const refusal = await refused.locator('#auth-message').innerText();
  check('a wrong token shows the refusal', refusal.includes('401'), refusal);
  await refused.screenshot({ path: join(outDir, 'live-view-refused.png') });
  // Only the page under test draws during the budget runs (they share the GPU process).
  await operatorPage.close();
  await refused.close();

  // ---- tablet: portrait and landscape, touch only (hasTouch, isMobile, 2x pixels)
  for (const [name, width, height] of [['portrait', 768, 1024], ['landscape', 1024, 768]]) {
    const tablet = await browser.newContext({ viewport: { width, height }, hasTouch: true, isMobile: true, deviceScaleFactor: 2 });
    const tab = await tablet.newPage();
    const tabErrors = [];
    tab.on('pageerror', (e) => tabErrors.push(String(e)));
    tab.on('console', (m) => { if (m.type() === 'error' && !/status of 404/.test(m.text())) tabErrors.push(m.text()); });
    await tab.goto(`${pageBase}#token=${viewerToken}`);
    await until(`the ${name} tablet to draw the mesh`, async () => Number(await tab.locator('#triangles').innerText()) === faces, 30000);
    // Usable: the numbers and the Fit button on screen, the canvas large.
    const inView = async (selector) => {
      const box = await tab.locator(selector).boundingBox();
      return box !== null && box.width > 0 && box.x >= 0 && box.y >= 0 && box.x + box.width <= width && box.y + box.height <= height;
    };
    const visible = [];
    for (const selector of ['#fit', '#triangles', '#levels-done', '#state', '#revision']) if (!(await inView(selector))) visible.push(selector);
    check(`tablet ${name}: the numbers and Fit are on screen`, visible.length === 0, visible.length ? `off screen: ${visible.join(' ')}` : '');
    const canvasBox = await tab.locator('#viewport canvas').boundingBox();
    const canvasShare = canvasBox ? (canvasBox.width * canvasBox.height) / (width * height) : 0;
    check(`tablet ${name}: the canvas takes a good part of the screen`, canvasShare >= 0.4,
          `${Math.round(canvasBox?.width)}x${Math.round(canvasBox?.height)} CSS px, ${(100 * canvasShare).toFixed(0)}% of the screen`);
    await tab.tap('#fit');
    await sleep(500);
    const before = await tab.locator('#viewport canvas').screenshot();
    const lit = await litShare(tab, before);
    check(`tablet ${name}: the canvas is not blank`, lit > 0.01, `${(100 * lit).toFixed(1)}% of pixels show the part`);
    // Orbit with one finger: a drag across the canvas through CDP touch events.
    const cdp = await tablet.newCDPSession(tab);
    const cx = canvasBox.x + canvasBox.width / 2, cy = canvasBox.y + canvasBox.height / 2;
    await cdp.send('Input.dispatchTouchEvent', { type: 'touchStart', touchPoints: [{ x: cx, y: cy }] });
    for (let k = 1; k <= 10; k++) {
      await cdp.send('Input.dispatchTouchEvent', { type: 'touchMove', touchPoints: [{ x: cx + 15 * k, y: cy + 4 * k }] });
      await sleep(16);
    }
    await cdp.send('Input.dispatchTouchEvent', { type: 'touchEnd', touchPoints: [] });
    await sleep(800);   // damping settles
    const after = await tab.locator('#viewport canvas').screenshot();
    const moved = await changedShare(tab, before, after);
    check(`tablet ${name}: a one-finger drag orbits the view`, moved > 0.01, `${(100 * moved).toFixed(1)}% of pixels changed`);
    await tab.screenshot({ path: join(outDir, `live-view-tablet-${name}.png`) });
    check(`tablet ${name}: no console error`, tabErrors.length === 0, tabErrors.join(' | '));
    await tablet.close();
  }

  // ---- budget: a 200,000-triangle mesh drawn within 100 ms of its mesh
  // event, the page responsive meanwhile. The page times each update from
  // the moment it handles the event (here window.lamina.reload(), which
  // stands for the WebSocket message) to the moment a WebGL fence after the
  // frame drawing the new mesh is signalled (the GPU finished it). Meanwhile
  // the test clicks the side panel every 40 ms (discrete input, dispatched at once, not
  // held for the next frame as a pointermove is) and the page records how
  // long each pointerdown waited, the longest gap of a 5 ms timer and the
  // longest main-thread task. An orbit is measured after, as frames/s.
  const served = await serveBigMesh(syntheticPly(200000));
  if (!served.ok) throw new Error(`the proxy did not take the big mesh: HTTP ${served.status}`);
  await sleep(2500);   // a status poll sees BIG_REVISION before the timed runs
  const runs = [];
  const box = await page.locator('#viewport canvas').boundingBox();
  const aside = await page.locator('aside').boundingBox();
  for (let i = 0; i < 7; i++) {
    await page.evaluate(() => {
      const probe = { inputWaits: [], timerGap: 0, longTasks: [] };
      window.__probe = probe;
      let last = performance.now();
      probe.timer = setInterval(() => { const now = performance.now(); probe.timerGap = Math.max(probe.timerGap, now - last); last = now; }, 5);
      probe.onDown = (e) => probe.inputWaits.push(performance.now() - e.timeStamp);
      document.addEventListener('pointerdown', probe.onDown);
      if (typeof PerformanceObserver !== 'undefined' && PerformanceObserver.supportedEntryTypes?.includes('longtask')) {
        probe.observer = new PerformanceObserver((list) => { for (const e of list.getEntries()) probe.longTasks.push(e.duration); });
        probe.observer.observe({ type: 'longtask' });
      }
      // What the longest frame's time went to, by script (Long Animation Frames).
      probe.frames = [];
      if (PerformanceObserver.supportedEntryTypes?.includes('long-animation-frame')) {
        probe.loaf = new PerformanceObserver((list) => { for (const e of list.getEntries()) probe.frames.push(e.toJSON()); });
        probe.loaf.observe({ type: 'long-animation-frame' });
      }
    });
    let updating = true;
    const update = page.evaluate(async () => {
      await window.lamina.reload();
      return { ms: window.lamina.lastUpdateMs, numbersMs: window.lamina.lastNumbersMs, phases: window.lamina.lastUpdatePhases };
    }).finally(() => { updating = false; });
    for (let k = 0; updating && k < 100; k++) { await page.mouse.click(aside.x + 20, aside.y + aside.height - 20); await sleep(40); }
    const run = await update;
    run.responsiveness = await page.evaluate(async () => {
      const probe = window.__probe;
      await new Promise((r) => setTimeout(r, 50));
      clearInterval(probe.timer);
      probe.observer?.disconnect();
      probe.loaf?.disconnect();
      const longest = probe.frames.sort((a, b) => b.duration - a.duration)[0];
      // A long frame whose scripts are short and whose blocking time is 0 was
      // waiting (for the GPU process or the CPU), not keeping the page busy.
      const where = longest ? `longest frame ${longest.duration.toFixed(0)} ms: ` + [
        ...longest.scripts.map((x) => `${x.invoker || x.invokerType} ${x.duration.toFixed(0)} ms`),
        `blocking ${longest.blockingDuration.toFixed(0)} ms`].join(', ') : 'no long frame';
      document.removeEventListener('pointerdown', probe.onDown);
      return { inputs: probe.inputWaits.length, inputWait: Math.max(0, ...probe.inputWaits), timerGap: probe.timerGap,
               longTask: Math.max(0, ...probe.longTasks), where };
    });
    runs.push(run);
  }
  runs.sort((a, b) => a.ms - b.ms);
  const samples = runs.map((r) => r.ms);
  const middle = runs[Math.floor(runs.length / 2)];
  const median = middle.ms;
  const fmt = (v) => v.toFixed(1);
  const phases = Object.entries(middle.phases || {}).map(([k, v]) => `${k} ${fmt(v)}`).join(', ');
  const numbers = runs.map((r) => r.numbersMs).sort((a, b) => a - b);
  const worst = (key) => Math.max(...runs.map((r) => r.responsiveness[key]));
  const inputs = runs.reduce((n, r) => n + r.responsiveness.inputs, 0);
  const gl = await page.evaluate(() => {
    const c = document.createElement('canvas').getContext('webgl2');
    const info = c && c.getExtension('WEBGL_debug_renderer_info');
    return info ? c.getParameter(info.UNMASKED_RENDERER_WEBGL) : 'unknown';
  });
  // One frame of that mesh once it is uploaded; and reading its body in the
  // page as one arrayBuffer() against reading its stream (what ply.js does),
  // alternating, 5 each.
  const medianOf = (values) => values.slice().sort((a, b) => a - b)[Math.floor(values.length / 2)];
  const redraws = [];
  for (let i = 0; i < 7; i++) redraws.push(await page.evaluate(() => window.lamina.redraw()));
  const reads = await page.evaluate(async () => {
    const timed = async (read) => {
      const from = performance.now();
      const bytes = await read(await fetch('/api/v1/mesh?format=ply', { cache: 'no-store' }));
      return { ms: performance.now() - from, bytes };
    };
    const whole = async (response) => (await response.arrayBuffer()).byteLength;
    const streamed = async (response) => {
      const stream = response.body.getReader();
      for (let bytes = 0; ;) {
        const { done, value } = await stream.read();
        if (done) return bytes;
        bytes += value.length;
      }
    };
    const out = { whole: [], streamed: [], bytes: [] };
    for (let i = 0; i < 5; i++) {
      const a = await timed(whole);
      const b = await timed(streamed);
      out.whole.push(a.ms);
      out.streamed.push(b.ms);
      out.bytes.push(a.bytes, b.bytes);
    }
    return out;
  });
  check('both ways of reading the big mesh got all of it', reads.bytes.every((n) => n === reads.bytes[0] && n > 3e6),
        `${reads.bytes[0]} bytes`);
  // An orbit of the 200,000-triangle mesh: frames drawn during a 2 s mouse drag.
  const framesBefore = await page.evaluate(() => window.lamina.frames);
  const dragStart = Date.now();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  for (let k = 0; Date.now() - dragStart < 2000; k++) {
    await page.mouse.move(box.x + box.width / 2 + 3 * (k % 60), box.y + box.height / 2 + (k % 20));
    await sleep(10);
  }
  await page.mouse.up();
  const dragSeconds = (Date.now() - dragStart) / 1000;
  const orbitFps = ((await page.evaluate(() => window.lamina.frames)) - framesBefore) / dragSeconds;
  const canvasSize = await page.evaluate(() => { const c = document.querySelector('#viewport canvas'); return `${c.width}x${c.height}`; });
  const slowest = runs.reduce((a, r) => (r.responsiveness.longTask > a.responsiveness.longTask ? r : a), runs[0]);
  const lines = [
    `mesh event -> 200000 triangles drawn (GPU fence signalled): median ${fmt(median)} ms of ${samples.map(fmt).join(', ')}`,
    `median run: ${phases} ms`,
    `mesh event -> triangles/revision numbers set: median ${fmt(numbers[Math.floor(numbers.length / 2)])} ms of ${numbers.map(fmt).join(', ')}`,
    `while updating (all ${runs.length} runs, ${inputs} clicks): worst pointerdown wait ${fmt(worst('inputWait'))} ms, ` +
      `worst 5 ms timer gap ${fmt(worst('timerGap'))} ms, longest main-thread task ${fmt(worst('longTask'))} ms (${slowest.responsiveness.where})`,
    `orbit (mouse drag, ${dragSeconds.toFixed(1)} s) of the 200000-triangle mesh: ${orbitFps.toFixed(1)} frames/s`,
    `one frame of the uploaded 200000-triangle mesh (next animation frame to GPU fence): median ${fmt(medianOf(redraws))} ms of ${redraws.map(fmt).join(', ')}`,
    `reading its ${(reads.bytes[0] / 1e6).toFixed(1)} MB body in the page: arrayBuffer() median ${fmt(medianOf(reads.whole))} ms, ` +
      `its stream median ${fmt(medianOf(reads.streamed))} ms (5 each, alternating)`,
    `renderer: ${gl}; canvas ${canvasSize} px; load average ${(await import('node:os')).loadavg()[0].toFixed(1)}`,
  ];
  writeFileSync(join(outDir, 'budget.txt'), lines.join('\n') + '\n');
  for (const line of lines) console.log(`figure: ${line}`);
  // The 100 ms budget is a figure, reported (budget.txt), not counted as a
  // pass or a failure: it depends on the machine's load.
  console.log(`${median <= 100 ? 'MET' : 'NOT MET'}: 100 ms budget for a 200,000-triangle mesh (${fmt(median)} ms)`);
  // Responsiveness is a figure too (it depends on the load as much); what is
  // checked is that the clicks were really made and handled.
  console.log(`${worst('inputWait') < 100 ? 'MET' : 'NOT MET'}: clicks handled within 100 ms while the mesh is prepared ` +
              `(worst ${fmt(worst('inputWait'))} ms of ${inputs} clicks)`);
  check('clicks made during the updates reached the page', inputs >= runs.length, `${inputs} clicks`);
  check('the drawn count follows the big mesh', Number(await text('triangles')) === 200000);

  // ---- Firefox: Debian's firefox-esr, driven by puppeteer-core over WebDriver
  // BiDi (Playwright's firefox driver needs Playwright's own patched build).
  // WebGL there is Mesa's llvmpipe, through EGL.
  const firefox = await puppeteer.launch({
    browser: 'firefox', executablePath: process.env.FIREFOX || '/usr/bin/firefox-esr', headless: true,
    extraPrefsFirefox: { 'webgl.force-enabled': true, 'webgl.disable-fail-if-major-performance-caveat': true },
    // Headless has no X display for GLX: WebGL only comes up through EGL.
    env: { ...process.env, LIBGL_ALWAYS_SOFTWARE: '1', MOZ_WEBGL_FORCE_EGL: '1' },
  });
  try {
    const fox = await firefox.newPage();
    await fox.setViewport({ width: 1280, height: 800 });
    const foxErrors = [];
    fox.on('console', (m) => { if (m.type() === 'error') foxErrors.push(m.text()); else if (process.env.LAMINA_VIEW_DEBUG) console.log(`firefox ${m.type()}: ${m.text()}`); });
    fox.on('pageerror', (e) => foxErrors.push(String(e)));
    const foxText = (id) => fox.$eval(`#${id}`, (e) => e.textContent);
    await serveBigMesh(null);   // laminad's own mesh first
    await fox.goto(`${pageBase}#token=${viewerToken}`);
    await until('firefox to draw the mesh', async () => Number(await foxText('revision')) === finished.mesh_revision, 30000)
      .catch(async (error) => {
        const messages = await fox.$eval('#messages', (e) => e.textContent).catch(() => '');
        throw new Error(`${error.message}; revision ${await foxText('revision')}, messages: ${messages}; console: ${foxErrors.join(' | ')}`);
      });
    check('firefox: triangles equals the PLY at the same revision', Number(await foxText('triangles')) === faces,
          `page ${await foxText('triangles')}, PLY ${faces} at revision ${finished.mesh_revision}`);
    await fox.click('#fit');
    await sleep(500);
    const foxShot = Buffer.from(await (await fox.$('#viewport canvas')).screenshot({ path: join(outDir, 'live-view-firefox.png') }));
    const foxLit = await litShare(page, foxShot);
    check('firefox: the canvas is not blank', foxLit > 0.01, `${(100 * foxLit).toFixed(1)}% of pixels show the part`);
    const foxGl = await fox.evaluate(() => {
      const c = document.createElement('canvas').getContext('webgl2');
      return c ? c.getParameter(c.RENDERER) : 'no WebGL2';
    });
    // The budget in firefox too: the same 200,000-triangle mesh, 5 timed updates.
    await serveBigMesh(syntheticPly(200000));
    const foxRuns = [];
    for (let i = 0; i < 5; i++)
      foxRuns.push(await fox.evaluate(async () => { await window.lamina.reload(); return { ms: window.lamina.lastUpdateMs, phases: window.lamina.lastUpdatePhases }; }));
    foxRuns.sort((a, b) => a.ms - b.ms);
    const foxMiddle = foxRuns[2];
    const foxLine = `firefox ${await firefox.version()} (${foxGl}): mesh event -> 200000 triangles drawn: median ${foxMiddle.ms.toFixed(1)} ms ` +
      `of ${foxRuns.map((r) => r.ms.toFixed(1)).join(', ')}; median run: ` +
      `${Object.entries(foxMiddle.phases || {}).map(([k, v]) => `${k} ${v.toFixed(1)}`).join(', ')} ms`;
    console.log(`figure: ${foxLine}`);
    writeFileSync(join(outDir, 'budget.txt'), `${foxLine}\n`, { flag: 'a' });
    check('firefox: the drawn count follows the big mesh', Number(await foxText('triangles')) === 200000);
    const foxRefused = await firefox.newPage();
    await foxRefused.goto(`${pageBase}#token=not-a-token`);
    await until('the refusal in firefox', async () => (await foxRefused.$eval('#auth-message', (e) => e.textContent)).includes('401'), 10000)
      .catch(() => false);
    check('firefox: a wrong token shows the refusal', (await foxRefused.$eval('#auth-message', (e) => e.textContent)).includes('401'));
    // A refused page logs its 401s; only the page under test must be clean.
    check('firefox: no console error', foxErrors.length === 0, foxErrors.join(' | '));
  } finally {
    await firefox.close();
  }

  check('no console error', consoleErrors.length === 0, consoleErrors.join(' | '));
  check('no request leaves laminad', external.length === 0, external.join(' '));
} catch (error) {
  console.log(`FAIL: ${error.message}`);
  failed = true;
} finally {
  if (browser) await browser.close();
  proxy.kill('SIGTERM');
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
