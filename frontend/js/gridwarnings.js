// Which of the grid's warnings the labeller needs to see (pure). The server warns about every axis
// with fewer than 3 distinct seed columns/rows, which is every common 3-click start; such an axis
// warning is worth a look only when the suggestions are actually in doubt: some suggestion sits where
// the scan shows no product (presence score < 1) or where the scan cannot tell (score null). When
// every suggestion stands on a product the scan sees, the grid is confirmed by the scan itself.
// Other warnings (size unknown, extent) are always shown.

export const PRESENT = 1; // a suggestion's `score` (the server's presence) >= this: a product is seen there

const AXIS = /^axis [uv]: only \d+ distinct/;

/** True when the scan does not confirm a product under suggestion `s` (scored, but weak or unknown). */
export const inDoubt = (s) => "score" in s && !(s.score >= PRESENT);

/**
 * @param {string[]} warnings the server's warnings for the grid
 * @param {Array<{score?: number|null}>} suggestions the grid's suggestions as the server sent them
 * @returns {string[]} the warnings to show, in order
 */
export function warningsInDoubt(warnings, suggestions) {
  const doubt = (suggestions ?? []).some(inDoubt);
  return (warnings ?? []).filter((w) => doubt || !AXIS.test(w));
}
