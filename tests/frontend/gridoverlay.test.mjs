import { test } from "node:test";
import assert from "node:assert/strict";
import { gridOverlay, projector } from "../../frontend/js/gridoverlay.js";
import { warningsInDoubt } from "../../frontend/js/gridwarnings.js";

const K = [[600, 0, 320], [0, 600, 240], [0, 0, 1]];
// Looking straight down from 1 m: camera x = world x, camera y = world -y, camera z = world -z.
const topDown = { K, T_world_camera: [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1], [0, 0, 0, 1]] };
const grid = { origin: [0, 0, 0], axes: [[1, 0, 0], [0, 1, 0]], steps: [0.1, 0.05], counts: [3, 2] };
const close = (a, b) => assert.ok(Math.abs(a - b) < 1e-9, `${a} != ${b}`);

test("a point below the camera projects through the pinhole; one behind it does not", () => {
  const p = projector(topDown);
  const q = p([0.1, 0.2, 0]);
  close(q.u, 320 + 60);
  close(q.v, 240 - 120);
  assert.equal(p([0, 0, 2]), null);
  assert.equal(projector(null), null);
});

test("one quad per cell, the outline spans every cell, and adding a column widens it", () => {
  const { cells, outline } = gridOverlay(grid, topDown);
  assert.equal(cells.length, 6);
  // cell (0, 0) spans x in [-0.05, 0.05], y in [-0.025, 0.025]: 60 x 30 pixels around (320, 240)
  close(cells[0][0].u, 290);
  close(cells[0][1].u, 350);
  close(cells[0][0].v, 255);
  close(outline[0].u, 290);
  close(outline[1].u, 290 + 3 * 60);
  const wider = gridOverlay({ ...grid, counts: [4, 2] }, topDown);
  assert.equal(wider.cells.length, 8);
  close(wider.outline[1].u, 290 + 4 * 60);
});

test("a staggered grid shifts every other row by its stagger and has no single outline", () => {
  const { cells, outline } = gridOverlay({ ...grid, stagger: 0.5 }, topDown);
  close(cells[3][0].u - cells[0][0].u, 30);
  assert.deepEqual(outline, []);
});

test("no camera or no grid: nothing to draw", () => {
  assert.deepEqual(gridOverlay(grid, {}), { cells: [], outline: [] });
  assert.deepEqual(gridOverlay(null, topDown), { cells: [], outline: [] });
});

test("axis warnings only when the suggestions are in doubt; other warnings always", () => {
  const axis = "axis u: only 2 distinct columns among the seeds; the step came from the scan and the product size - click one more product along this axis to confirm";
  const alone = "axis v: only 2 distinct rows among the seeds; the step came from the seeds alone - click one more product along this axis to confirm";
  const size = "object size unknown: 66 x 66 mm footprint from the seed spacing";
  const seen = [{ score: 1600000 }, { score: 2.9 }, { score: 1 }];
  assert.deepEqual(warningsInDoubt([axis, alone, size], seen), [size]);
  assert.deepEqual(warningsInDoubt([axis, alone], [...seen, { score: 0.4 }]), [axis, alone]);
  assert.deepEqual(warningsInDoubt([axis], [...seen, { score: null }]), [axis]); // the scan cannot tell
  assert.deepEqual(warningsInDoubt([axis], [{ u: 1, v: 2 }]), []); // not snapped: no evidence either way
  assert.deepEqual(warningsInDoubt(undefined, undefined), []);
});
