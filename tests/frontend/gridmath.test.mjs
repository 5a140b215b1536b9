import { test } from "node:test";
import assert from "node:assert/strict";
import {
  cellPosition, gridCentre, translateGrid, rotateGrid, changeStep, changeCount, pixelAxes,
  screenMove, clockwiseSign, rotateVector, MIN_STEP,
} from "../../frontend/js/gridmath.js";

const closeVec = (a, b, eps = 1e-9) =>
  a.forEach((x, i) => assert.ok(Math.abs(x - b[i]) < eps, `${JSON.stringify(a)} != ${JSON.stringify(b)}`));

// A 3 x 4 grid on the table plane z = 0.1, axes along world x and y.
const grid = () => ({
  origin: [0.1, 0.2, 0.1],
  axes: [[1, 0, 0], [0, 1, 0]],
  steps: [0.08, 0.06],
  counts: [3, 4],
  plane: { point: [0.1, 0.2, 0.1], normal: [0, 0, 1] },
});

// A camera looking straight down with image u along world x and v along world -y (500 px/m).
const project = (p) => ({ u: 320 + 500 * p[0], v: 240 - 500 * p[1] });
const suggestionsOf = (g) => {
  const out = [];
  for (let i = 0; i < g.counts[0]; i++)
    for (let j = 0; j < g.counts[1]; j++) out.push({ ...project(cellPosition(g, i, j)), index: [i, j] });
  return out;
};

test("cell positions step along the axes from the origin", () => {
  closeVec(cellPosition(grid(), 2, 3), [0.26, 0.38, 0.1]);
  closeVec(gridCentre(grid()), [0.18, 0.29, 0.1]);
});

test("translate moves origin and plane point and leaves the input alone", () => {
  const g = grid();
  const t = translateGrid(g, [0.01, -0.02, 0]);
  closeVec(t.origin, [0.11, 0.18, 0.1]);
  closeVec(t.plane.point, [0.11, 0.18, 0.1]);
  closeVec(g.origin, [0.1, 0.2, 0.1]);
});

test("rotating about the centre keeps the centre and the axes orthonormal", () => {
  const r = rotateGrid(grid(), 0.3);
  closeVec(gridCentre(r), gridCentre(grid()));
  closeVec(r.axes[0], [Math.cos(0.3), Math.sin(0.3), 0]);
  closeVec(r.axes[1], [-Math.sin(0.3), Math.cos(0.3), 0]);
  const back = rotateGrid(r, -0.3);
  closeVec(back.origin, grid().origin);
});

test("rotateVector about z by a quarter turn maps x to y", () => {
  closeVec(rotateVector([1, 0, 0], [0, 0, 1], Math.PI / 2), [0, 1, 0]);
});

test("step and count edits are clamped", () => {
  assert.equal(changeStep(grid(), 1, 0.002).steps[1], 0.062);
  assert.equal(changeStep(grid(), 0, -1).steps[0], MIN_STEP);
  assert.deepEqual(changeCount(grid(), 0, 1).counts, [4, 4]);
  assert.deepEqual(changeCount(changeCount(grid(), 1, -10), 0, 0).counts, [3, 1]);
});

test("pixelAxes measures image motion per metre from neighbouring suggestions", () => {
  const [c1, c2] = pixelAxes(grid(), suggestionsOf(grid()));
  closeVec([c1.u, c1.v], [500, 0]);
  closeVec([c2.u, c2.v], [0, -500]);
});

test("screenMove 'up' moves the grid so that its image moves up", () => {
  const g = grid();
  const sugs = suggestionsOf(g);
  for (const dir of [{ u: 0, v: -1 }, { u: 1, v: 0 }, { u: -1, v: 0 }, { u: 0, v: 1 }]) {
    const moved = translateGrid(g, screenMove(g, sugs, dir, 0.005));
    const a = project(cellPosition(g, 0, 0));
    const b = project(cellPosition(moved, 0, 0));
    closeVec([(b.u - a.u) / 2.5, (b.v - a.v) / 2.5], [dir.u, dir.v]);
  }
});

test("clockwiseSign says which rotation turns the grid clockwise in the image", () => {
  const g = grid();
  const sign = clockwiseSign(g, suggestionsOf(g));
  // A camera looking down sees the world as from above: a positive (ccw from above) turn looks
  // counter-clockwise, so clockwise needs a negative angle.
  assert.equal(sign, -1);
  const r = rotateGrid(g, sign * 0.1);
  const a0 = project(cellPosition(g, 1, 0));
  const a1 = project(cellPosition(r, 1, 0));
  const c = project(gridCentre(g));
  const before = Math.atan2(a0.v - c.v, a0.u - c.u);
  const after = Math.atan2(a1.v - c.v, a1.u - c.u);
  assert.ok(after > before, `${after} should exceed ${before} (clockwise on screen)`);
});

test("clockwiseSign flips for a mirrored camera", () => {
  const g = grid();
  const mirrored = suggestionsOf(g).map((s) => ({ ...s, v: 480 - s.v }));
  assert.equal(clockwiseSign(g, mirrored), 1);
});

test("pixelAxes falls back for a single row of suggestions", () => {
  const g = { ...grid(), counts: [3, 1] };
  const [c1, c2] = pixelAxes(g, suggestionsOf(g));
  closeVec([c1.u, c1.v], [500, 0]);
  assert.ok(Math.abs(c1.u * c2.u + c1.v * c2.v) < 1e-9);
});
