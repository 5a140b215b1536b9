// Pure edits of the grid object returned by /grid/suggest, done in JS before /grid/render.
// grid = {origin: [x,y,z], axes: [a1, a2], steps: [s1, s2], counts: [n1, n2], plane: {point, normal}}:
// world-frame metres on the tray plane; cell (i, j) sits at origin + i*s1*a1 + j*s2*a2.
// Suggestions are [{u, v, yaw, position, index: [i, j]}] (image pixels for u, v).

export const MIN_STEP = 0.005; // metres

const add = (a, b) => a.map((x, i) => x + b[i]);
const sub = (a, b) => a.map((x, i) => x - b[i]);
const scale = (a, s) => a.map((x) => x * s);
const dot = (a, b) => a.reduce((acc, x, i) => acc + x * b[i], 0);
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => Math.sqrt(dot(a, a));

function checkGrid(grid) {
  const ok =
    grid && Array.isArray(grid.origin) && grid.origin.length === 3 &&
    Array.isArray(grid.axes) && grid.axes.length === 2 &&
    Array.isArray(grid.steps) && grid.steps.length === 2 &&
    Array.isArray(grid.counts) && grid.counts.length === 2;
  if (!ok) throw new Error(`expected a grid {origin, axes, steps, counts}, got ${JSON.stringify(grid)}`);
}

/** A deep copy, so that edits never alias the previous grid (undo keeps it). */
export function cloneGrid(grid) {
  return JSON.parse(JSON.stringify(grid));
}

/** Unit normal of the grid plane (plane.normal, or a1 x a2 when the plane is missing). */
export function planeNormal(grid) {
  const n = grid.plane?.normal ?? cross(grid.axes[0], grid.axes[1]);
  return scale(n, 1 / norm(n));
}

/** World position (metres) of cell (i, j). */
export function cellPosition(grid, i, j) {
  checkGrid(grid);
  return add(add(grid.origin, scale(grid.axes[0], i * grid.steps[0])), scale(grid.axes[1], j * grid.steps[1]));
}

/** World position (metres) of the grid's centre. */
export function gridCentre(grid) {
  return cellPosition(grid, (grid.counts[0] - 1) / 2, (grid.counts[1] - 1) / 2);
}

/** The grid moved by a world vector (metres). */
export function translateGrid(grid, vector) {
  checkGrid(grid);
  const out = cloneGrid(grid);
  out.origin = add(grid.origin, vector);
  if (out.plane?.point) out.plane.point = add(grid.plane.point, vector);
  return out;
}

/** Rodrigues: v rotated by angle (radians) about unit axis n. */
export function rotateVector(v, n, angle) {
  const c = Math.cos(angle);
  const s = Math.sin(angle);
  return add(add(scale(v, c), scale(cross(n, v), s)), scale(n, dot(n, v) * (1 - c)));
}

/** The grid rotated by angle (radians, right-handed about the plane normal) about its centre. */
export function rotateGrid(grid, angle) {
  checkGrid(grid);
  const n = planeNormal(grid);
  const centre = gridCentre(grid);
  const out = cloneGrid(grid);
  out.axes = grid.axes.map((a) => rotateVector(a, n, angle));
  out.origin = add(centre, rotateVector(sub(grid.origin, centre), n, angle));
  return out;
}

/** The grid with step k (0 or 1) changed by delta metres, never below MIN_STEP; the corner cell stays. */
export function changeStep(grid, k, delta) {
  checkGrid(grid);
  const out = cloneGrid(grid);
  out.steps[k] = Math.max(MIN_STEP, grid.steps[k] + delta);
  return out;
}

/** The grid with count k (0 or 1) changed by delta cells, never below 1. */
export function changeCount(grid, k, delta) {
  checkGrid(grid);
  const out = cloneGrid(grid);
  out.counts[k] = Math.max(1, Math.round(grid.counts[k] + delta));
  return out;
}

/**
 * How the image moves per metre along each grid axis, measured from neighbouring suggestions.
 * @returns {[{u, v}|null, {u, v}|null]} pixels per metre along a1 and a2 (null when unmeasured)
 */
export function pixelAxes(grid, suggestions) {
  const byIndex = new Map(suggestions.map((s) => [s.index?.join(","), s]));
  const result = [null, null];
  for (const k of [0, 1]) {
    let su = 0;
    let sv = 0;
    let n = 0;
    for (const s of suggestions) {
      if (!s.index) continue;
      const next = byIndex.get(k === 0 ? `${s.index[0] + 1},${s.index[1]}` : `${s.index[0]},${s.index[1] + 1}`);
      if (!next) continue;
      su += next.u - s.u;
      sv += next.v - s.v;
      n += 1;
    }
    if (n > 0) result[k] = { u: su / n / grid.steps[k], v: sv / n / grid.steps[k] };
  }
  if (result[0] && !result[1]) result[1] = { u: -result[0].v, v: result[0].u };
  if (result[1] && !result[0]) result[0] = { u: result[1].v, v: -result[1].u };
  if (!result[0]) return [{ u: 1, v: 0 }, { u: 0, v: 1 }];
  return result;
}

/**
 * World vector (metres) of length `metres` on the plane that moves the grid in the image direction
 * `dir` ({u, v}, e.g. {u: 0, v: -1} for up).
 */
export function screenMove(grid, suggestions, dir, metres) {
  const [c1, c2] = pixelAxes(grid, suggestions);
  const det = c1.u * c2.v - c2.u * c1.v;
  let alpha;
  let beta;
  if (Math.abs(det) < 1e-9) {
    alpha = dir.u;
    beta = dir.v;
  } else {
    alpha = (dir.u * c2.v - c2.u * dir.v) / det;
    beta = (c1.u * dir.v - dir.u * c1.v) / det;
  }
  const len = Math.hypot(alpha, beta) || 1;
  return add(scale(grid.axes[0], (alpha / len) * metres), scale(grid.axes[1], (beta / len) * metres));
}

/**
 * +1 when a positive rotateGrid angle turns the grid clockwise on screen (image v points down),
 * -1 otherwise.
 */
export function clockwiseSign(grid, suggestions) {
  const [c1, c2] = pixelAxes(grid, suggestions);
  const n = planeNormal(grid);
  const turned = cross(n, grid.axes[0]); // where a1 goes under a small positive rotation
  const b = dot(turned, grid.axes[1]) / dot(grid.axes[1], grid.axes[1]);
  const a = dot(turned, grid.axes[0]);
  const img = { u: a * c1.u + b * c2.u, v: a * c1.v + b * c2.v };
  const crossZ = c1.u * img.v - c1.v * img.u; // > 0: from a1's image towards +v, i.e. clockwise
  return crossZ >= 0 ? 1 : -1;
}
