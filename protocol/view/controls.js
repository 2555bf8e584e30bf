// Which operator controls apply in each scan state (the states of
// GET /api/v1/status, DESIGN.md section 4.3), as laminad's scan session
// accepts them: a control that would only be refused (409) is disabled. No
// three.js here, so that Node can test it (tests/protocol/view/controls_test.mjs).
//
//   idle, done, aborted        no scan runs: Start (the configured plan)
//   homing, scanning, refining the machine works: Pause, Abort
//   paused                     Resume, Abort
//   fault                      a device fault: the scan waits for the operator,
//                              Resume (which reopens the machine) or Abort
//
// A fault that ends the scan (the journal cannot be written, the skin cannot
// be closed) shows the same state, and there Start would apply, not Resume:
// the status does not tell the two apart (yet), so the page offers the
// controls of the common case and shows laminad's 409 reply for the other.

export const CONTROLS = ['start', 'pause', 'resume', 'abort'];

const ENABLED = {
  idle: ['start'],
  done: ['start'],
  aborted: ['start'],
  homing: ['pause', 'abort'],
  scanning: ['pause', 'abort'],
  refining: ['pause', 'abort'],
  paused: ['resume', 'abort'],
  fault: ['resume', 'abort'],
};

/// { start, pause, resume, abort }: true where the control applies in
/// `state`; all false for a state not known (yet), so nothing is offered
/// before the page knows what the scan is doing.
export function controlsFor(state) {
  const enabled = Object.hasOwn(ENABLED, state) ? ENABLED[state] : [];
  return Object.fromEntries(CONTROLS.map((name) => [name, enabled.includes(name)]));
}
