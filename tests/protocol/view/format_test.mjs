// The live view's machine-time text (protocol/view/format.js).
// Run: node --test tests/protocol/view/format_test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { machineTime } from '../../../protocol/view/format.js';

test('under a minute: seconds to a tenth', () => {
  assert.equal(machineTime(0), '0.0 s');
  assert.equal(machineTime(12.34), '12.3 s');
  assert.equal(machineTime(59.94), '59.9 s');
});

test('minutes and seconds, never "1 min 60 s"', () => {
  assert.equal(machineTime(59.96), '1 min 00 s');
  assert.equal(machineTime(119.6), '2 min 00 s');
  assert.equal(machineTime(245), '4 min 05 s');
  assert.equal(machineTime(3599.4), '59 min 59 s');
});

test('hours and minutes for a long scan', () => {
  assert.equal(machineTime(3599.6), '1 h 00 min');
  assert.equal(machineTime(46639), '12 h 57 min');   // the demo's 40-level sphere
  assert.equal(machineTime(100 * 3600 + 59), '100 h 00 min');
});

test('nothing to show is a dash, not "NaN s"', () => {
  for (const value of [undefined, null, NaN, Infinity, -1, '12'])
    assert.equal(machineTime(value), '—', String(value));
});
