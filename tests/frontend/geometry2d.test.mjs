import { test } from "node:test";
import assert from "node:assert/strict";
import {
  wrapAngle, yawFromDrag, hitTest, inPolygon, selectInBox, selectInPolygon, moveLabels, turnLabels,
  freshSuggestions, minSpacing, arrowTip,
} from "../../frontend/js/geometry2d.js";

const close = (a, b, eps = 1e-9) => assert.ok(Math.abs(a - b) < eps, `${a} != ${b}`);
const identity = (p) => ({ x: p.u, y: p.v });

test("wrapAngle maps into (-pi, pi] and keeps pi", () => {
  close(wrapAngle(3 * Math.PI), Math.PI);
  close(wrapAngle(-Math.PI), Math.PI);
  close(wrapAngle(-3 * Math.PI / 2), Math.PI / 2);
  for (let a = -20; a < 20; a += 0.37) {
    const w = wrapAngle(a);
    assert.ok(w > -Math.PI && w <= Math.PI);
    close(Math.cos(w), Math.cos(a), 1e-9);
    close(Math.sin(w), Math.sin(a), 1e-9);
  }
});

test("yawFromDrag points down the image for a drag towards larger v", () => {
  close(yawFromDrag({ u: 5, v: 5 }, { u: 5, v: 50 }), Math.PI / 2);
  close(yawFromDrag({ u: 5, v: 5 }, { u: 0, v: 5 }), Math.PI);
});

test("hitTest picks the nearest label within the radius and nothing outside it", () => {
  const labels = [{ id: 1, u: 10, v: 10 }, { id: 2, u: 16, v: 10 }];
  assert.equal(hitTest(labels, { x: 14, y: 10 }, identity, 8).id, 2);
  assert.equal(hitTest(labels, { x: 11, y: 11 }, identity, 8).id, 1);
  assert.equal(hitTest(labels, { x: 40, y: 40 }, identity, 8), null);
});

test("hitTest measures the radius in screen pixels, so zooming in shrinks it in the image", () => {
  const labels = [{ id: 1, u: 10, v: 10 }];
  const zoomed = (p) => ({ x: p.u * 4, y: p.v * 4 });
  assert.equal(hitTest(labels, { x: 44, y: 40 }, zoomed, 8).id, 1);
  assert.equal(hitTest(labels, { x: 52, y: 40 }, zoomed, 8), null);
});

test("arrowTip lies length pixels along the yaw", () => {
  const tip = arrowTip({ u: 0, v: 0, yaw: Math.PI / 2 }, identity, 20);
  close(tip.x, 0, 1e-12);
  close(tip.y, 20);
});

test("box selection takes labels inside corners given in any order", () => {
  const labels = [{ id: "a", u: 1, v: 1 }, { id: "b", u: 5, v: 5 }, { id: "c", u: 9, v: 2 }];
  assert.deepEqual(selectInBox(labels, { u: 6, v: 6 }, { u: 0, v: 0 }), ["a", "b"]);
});

test("lasso selection follows a concave outline", () => {
  // an L shape: the notch at (7, 7) is outside
  const poly = [{ u: 0, v: 0 }, { u: 10, v: 0 }, { u: 10, v: 4 }, { u: 4, v: 4 }, { u: 4, v: 10 }, { u: 0, v: 10 }];
  assert.equal(inPolygon({ u: 2, v: 8 }, poly), true);
  assert.equal(inPolygon({ u: 8, v: 2 }, poly), true);
  assert.equal(inPolygon({ u: 7, v: 7 }, poly), false);
  const labels = [{ id: 1, u: 2, v: 8 }, { id: 2, u: 7, v: 7 }];
  assert.deepEqual(selectInPolygon(labels, poly), [1]);
  assert.equal(inPolygon({ u: 1, v: 1 }, poly.slice(0, 2)), false);
});

test("group move and turn produce one change per label", () => {
  const labels = [{ id: 1, u: 2, v: 3, yaw: 3 }, { id: 2, u: 4, v: 5, yaw: 0 }];
  assert.deepEqual(moveLabels(labels, 1, -1), [{ id: 1, u: 3, v: 2 }, { id: 2, u: 5, v: 4 }]);
  const turned = turnLabels(labels, 0.5);
  close(turned[0].yaw, 3.5 - 2 * Math.PI);
  close(turned[1].yaw, 0.5);
});

test("freshSuggestions drops suggestions on cells already labelled", () => {
  const sugs = [{ u: 0, v: 0 }, { u: 50, v: 0 }, { u: 100, v: 0 }];
  const labels = [{ u: 3, v: 2 }, { u: 100, v: 40 }];
  assert.deepEqual(freshSuggestions(sugs, labels, 20), [{ u: 50, v: 0 }, { u: 100, v: 0 }]);
  assert.equal(minSpacing(sugs), 50);
  assert.equal(minSpacing([]), Infinity);
});
