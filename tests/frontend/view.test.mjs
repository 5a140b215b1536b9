import { test } from "node:test";
import assert from "node:assert/strict";
import { ViewTransform, MAX_SCALE } from "../../frontend/js/view.js";

const close = (a, b, eps = 1e-9) => assert.ok(Math.abs(a - b) < eps, `${a} != ${b}`);

test("toImage inverts toScreen", () => {
  const t = new ViewTransform({ scale: 2.5, tx: 13, ty: -7 });
  const p = t.toImage(t.toScreen({ u: 101.5, v: 33.25 }));
  close(p.u, 101.5);
  close(p.v, 33.25);
});

test("zoomAt keeps the image point under the cursor fixed", () => {
  const t = new ViewTransform({ scale: 1, tx: 10, ty: 20 });
  const at = { x: 300, y: 200 };
  const before = t.toImage(at);
  t.zoomAt(1.7, at);
  const after = t.toImage(at);
  close(before.u, after.u);
  close(before.v, after.v);
  close(t.scale, 1.7);
});

test("zoom is clamped to the maximum scale", () => {
  const t = new ViewTransform();
  t.zoomAt(1e6, { x: 0, y: 0 });
  assert.equal(t.scale, MAX_SCALE);
});

test("fit centres the image and fills the limiting dimension", () => {
  const t = new ViewTransform();
  t.fit(640, 480, 1000, 500, 10);
  close(t.scale, 1); // min((1000 - 20) / 640, (500 - 20) / 480)
  const tl = t.toScreen({ u: 0, v: 0 });
  const br = t.toScreen({ u: 640, v: 480 });
  close(tl.y, 10);
  close(br.y, 490);
  close((tl.x + br.x) / 2, 500);
});

test("fit rejects an empty image", () => {
  assert.throws(() => new ViewTransform().fit(0, 10, 100, 100), /positive image size/);
});

test("fitBox centres a region of the image and fills the view with it, up to maxScale", () => {
  const v = new ViewTransform();
  v.fitBox({ u0: 100, v0: 50, u1: 300, v1: 150 }, 500, 300, { margin: 50 });
  assert.equal(v.scale, 2); // min((500-100)/200, (300-100)/100)
  const c = v.toScreen({ u: 200, v: 100 });
  assert.deepEqual(c, { x: 250, y: 150 });
  v.fitBox({ u0: 0, v0: 0, u1: 2, v1: 2 }, 500, 300, { maxScale: 3 });
  assert.equal(v.scale, 3);
});
