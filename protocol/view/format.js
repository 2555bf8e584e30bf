// How the live view writes machine time: tenths of a second under a
// minute, then minutes and seconds, then hours and minutes (a touch-probe
// scan of a part takes hours of machine time). No three.js here, so that
// Node can test it (tests/protocol/view/format_test.mjs).

/// "12.3 s", "4 min 05 s", "12 h 57 min"; "—" when there is no time to show.
export function machineTime(s) {
  if (typeof s !== 'number' || !Number.isFinite(s) || s < 0) return '—';
  if (s < 59.95) return `${s.toFixed(1)} s`;
  const total = Math.round(s);
  const hours = Math.floor(total / 3600);
  const minutes = Math.floor((total % 3600) / 60);
  if (hours > 0) return `${hours} h ${String(minutes).padStart(2, '0')} min`;
  return `${minutes} min ${String(total % 60).padStart(2, '0')} s`;
}
