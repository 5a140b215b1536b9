import { test } from "node:test";
import assert from "node:assert/strict";
import { YawMapper } from "../../frontend/js/camera2d.js";

const close = (a, b, eps = 1e-9) => assert.ok(Math.abs(Math.atan2(Math.sin(a - b), Math.cos(a - b))) < eps, `${a} != ${b}`);
const K = [[600, 0, 320], [0, 600, 240], [0, 0, 1]];
// Looking straight down from 1 m: camera x = world x, camera y = world -y, camera z = world -z.
const topDown = { K, T_world_camera: [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1], [0, 0, 0, 1]] };

function tilted(angle) {
  // the top-down camera turned about its own x axis by `angle`
  const c = Math.cos(angle);
  const s = Math.sin(angle);
  const Rx = [[1, 0, 0], [0, c, -s], [0, s, c]];
  const R = [[1, 0, 0], [0, -1, 0], [0, 0, -1]];
  const M = R.map((row) => [0, 1, 2].map((j) => row.reduce((acc, x, k) => acc + x * Rx[k][j], 0)));
  return { K, T_world_camera: [[...M[0], 0.1], [...M[1], -0.2], [...M[2], 0.9], [0, 0, 0, 1]] };
}

/** Pinhole projection of a world point, for a finite-difference check. */
function project(camera, p) {
  const T = camera.T_world_camera;
  const t = [T[0][3], T[1][3], T[2][3]];
  const d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
  const c = [0, 1, 2].map((i) => T[0][i] * d[0] + T[1][i] * d[1] + T[2][i] * d[2]);
  return { u: (K[0][0] * c[0]) / c[2] + K[0][2], v: (K[1][1] * c[1]) / c[2] + K[1][2] };
}

test("looking straight down, a world yaw shows as its mirror image in the image", () => {
  const m = new YawMapper(topDown);
  close(m.toImage(320, 240, 0.4), -0.4);
  close(m.toImage(10, 400, Math.PI / 2), -Math.PI / 2);
  assert.equal(m.clockwise(320, 240), -1);
});

test("fromImage inverts toImage anywhere in a tilted view", () => {
  const m = new YawMapper(tilted(0.3));
  for (const [u, v] of [[320, 240], [20, 30], [600, 450]]) {
    for (let yaw = -3; yaw < 3; yaw += 0.7) close(m.fromImage(u, v, m.toImage(u, v, yaw)), yaw, 1e-9);
  }
});

test("toImage agrees with projecting a short horizontal step on the table", () => {
  const cam = tilted(0.25);
  const m = new YawMapper(cam);
  const p = [0.05, -0.1, 0.1];
  for (const yaw of [0, 1, 2.5, -2]) {
    const q = [p[0] + 1e-5 * Math.cos(yaw), p[1] + 1e-5 * Math.sin(yaw), p[2]];
    const a = project(cam, p);
    const b = project(cam, q);
    close(m.toImage(a.u, a.v, yaw), Math.atan2(b.v - a.v, b.u - a.u), 1e-4);
  }
});

test("without a camera the yaw is the image angle", () => {
  const m = new YawMapper(null);
  assert.equal(m.toImage(1, 2, 0.7), 0.7);
  assert.equal(m.fromImage(1, 2, 0.7), 0.7);
});
