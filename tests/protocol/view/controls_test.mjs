// Which operator controls the live view enables in each scan state
// (protocol/view/controls.js), checked against what laminad's scan session
// accepts in that state (daemon/scan_session.cpp: start refuses while a scan
// runs; pause while none runs or in a fault; resume unless paused or in a
// fault; abort while none runs). The browser test clicks them for real.
// Run: node --test tests/protocol/view/controls_test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { CONTROLS, controlsFor } from '../../../protocol/view/controls.js';

const only = (...names) => Object.fromEntries(CONTROLS.map((n) => [n, names.includes(n)]));

test('no scan runs: Start only', () => {
  for (const state of ['idle', 'done', 'aborted']) assert.deepEqual(controlsFor(state), only('start'), state);
});

test('the machine works: Pause and Abort, never Resume or Start', () => {
  for (const state of ['homing', 'scanning', 'refining']) assert.deepEqual(controlsFor(state), only('pause', 'abort'), state);
});

test('paused, or waiting after a fault: Resume and Abort', () => {
  assert.deepEqual(controlsFor('paused'), only('resume', 'abort'));
  assert.deepEqual(controlsFor('fault'), only('resume', 'abort'));
});

test('every state of the API has its controls; an unknown one none', () => {
  // DESIGN.md section 4.3: idle|homing|scanning|paused|refining|done|aborted|fault
  for (const state of ['idle', 'homing', 'scanning', 'paused', 'refining', 'done', 'aborted', 'fault'])
    assert.ok(Object.values(controlsFor(state)).some(Boolean), state);
  for (const state of [undefined, null, '', '—', 'constructor', 'toString', 'SCANNING'])
    assert.deepEqual(controlsFor(state), only(), String(state));
});
