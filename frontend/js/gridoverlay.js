// The grid drawn on the scan: its cells and outline projected into the image (pure).
// grid = {origin: [x,y,z], axes: [a1, a2], steps: [s1, s2], counts: [n1, n2], stagger?}: world metres,
// cell (i, j) centred at origin + (i + stagger (j mod 2)) s1 a1 + j s2 a2 (see gridmath.js).
// camera = {K: 3x3, T_world_camera: 4x4} (contract form); lens distortion is ignored, as in camera2d.js.

/**
 * Pinhole projection of world points.
 * @param {{K: number[][], T_world_camera: number[][]}} camera
 * @returns {(p: number[]) => ({u: number, v: number} | null)} image pixel of a world point (metres), null behind the camera
 */
export function projector(camera) {
  const K = camera?.K;
  const T = camera?.T_world_camera;
  if (!K || !T) return null;
  const t = [T[0][3], T[1][3], T[2][3]];
  return (p) => {
    const d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
    // p_camera = R_world_camera^T (p - t): component i is column i of R dotted with d
    const c = [0, 1, 2].map((i) => T[0][i] * d[0] + T[1][i] * d[1] + T[2][i] * d[2]);
    if (!(c[2] > 1e-6)) return null;
    return { u: K[0][0] * (c[0] / c[2]) + K[0][2], v: K[1][1] * (c[1] / c[2]) + K[1][2] };
  };
}

/** World point (metres) at fractional grid coordinates (i, j) without the stagger. */
function at(grid, i, j) {
  const [a1, a2] = grid.axes;
  const [s1, s2] = grid.steps;
  return grid.origin.map((o, k) => o + i * s1 * a1[k] + j * s2 * a2[k]);
}

/**
 * The grid's cells and outline in image pixels.
 * @returns {{cells: Array<Array<{u, v}>>, outline: Array<{u, v}>}} cells: one quad (4 corners) per cell;
 *   outline: the grid's border (4 corners; empty for a staggered grid, whose cells are its outline)
 */
export function gridOverlay(grid, camera) {
  const project = projector(camera);
  const empty = { cells: [], outline: [] };
  if (!project || !grid?.origin || !grid.axes || !grid.steps || !grid.counts) return empty;
  const [n1, n2] = grid.counts.map((n) => Math.max(0, Math.round(n)));
  const stagger = grid.stagger ?? 0;
  const quad = (i0, j0, i1, j1) => {
    const corners = [at(grid, i0, j0), at(grid, i1, j0), at(grid, i1, j1), at(grid, i0, j1)].map(project);
    return corners.every(Boolean) ? corners : null;
  };
  const cells = [];
  for (let j = 0; j < n2; j++) {
    const shift = stagger * (j % 2);
    for (let i = 0; i < n1; i++) {
      const q = quad(i + shift - 0.5, j - 0.5, i + shift + 0.5, j + 0.5);
      if (q) cells.push(q);
    }
  }
  const outline = stagger === 0 && n1 > 0 && n2 > 0 ? (quad(-0.5, -0.5, n1 - 0.5, n2 - 0.5) ?? []) : [];
  return { cells, outline };
}
