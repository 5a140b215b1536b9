// The canvas view: draws the scan, the depth overlay and the labels (thin renderer, redraws
// batched into one animation frame), and turns pointer input into labelling intents.

import { drawBadge } from "./arrival.js";
import { YawMapper } from "./camera2d.js";
import { ViewTransform } from "./view.js";
import { hitTest, arrowTip, yawFromDrag, selectInBox, selectInPolygon, wrapAngle } from "./geometry2d.js";

const HIT_PX = 12; // CSS pixels around a marker that count as a hit
const ARROW_PX = 24; // CSS pixels from a marker's centre to its arrow tip
const DRAG_PX = 5; // CSS pixels of motion before a press becomes a drag

const STYLE = {
  accepted: { stroke: "#22c55e", fill: "rgba(34,197,94,0.35)", dash: [] },
  suggested: { stroke: "#38bdf8", fill: "rgba(56,189,248,0.10)", dash: [4, 3] },
  rejected: { stroke: "#9ca3af", fill: "rgba(0,0,0,0)", dash: [2, 3] },
};

/**
 * Intents reported to the owner (all coordinates image pixels):
 * onPlace({u, v, yaw, dragged}), onSelect(ids, additive) -> the new selection (a Set),
 * onMove(ids, du, dv), onTurn(ids, dyaw), onViewChange().
 */
export class AnnotatorCanvas {
  constructor(canvas, intents) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.intents = intents;
    this.view = new ViewTransform();
    this.image = null;
    this.depth = null;
    this.showDepth = false;
    this.labels = [];
    this.selection = new Set();
    this.outcomes = new Map(); // label id -> {success, error}
    this.defaultYaw = 0; // world yaw of a label placed without a drag
    this.yawMap = new YawMapper(null); // world yaw <-> image arrow angle
    this._gesture = null;
    this._spaceDown = false;
    this._redrawRequest = null;
    this._bind();
    new ResizeObserver(() => this._resize()).observe(canvas);
    this._resize();
  }

  setImage(image) {
    this.image = image;
    this.fit();
  }

  fit() {
    if (!this.image) return;
    const r = this.canvas.getBoundingClientRect();
    this.view.fit(this.image.naturalWidth, this.image.naturalHeight, r.width, r.height);
    this.requestRedraw();
  }

  zoom(factor) {
    const r = this.canvas.getBoundingClientRect();
    this.view.zoomAt(factor, { x: r.width / 2, y: r.height / 2 });
    this.requestRedraw();
  }

  /** Client (page) coordinates of an image pixel, for tests and tooltips. */
  imageToClient(u, v) {
    const r = this.canvas.getBoundingClientRect();
    const s = this.view.toScreen({ u, v });
    return { x: r.left + s.x, y: r.top + s.y };
  }

  requestRedraw() {
    this._redrawRequest ??= requestAnimationFrame(() => {
      this._redrawRequest = null;
      this._draw();
    });
  }

  /** Draw now (from an animation frame the page's views already run in), dropping a requested redraw. */
  drawNow() {
    if (this._redrawRequest !== null) cancelAnimationFrame(this._redrawRequest);
    this._redrawRequest = null;
    this._draw();
  }

  _resize() {
    const dpr = window.devicePixelRatio || 1;
    const r = this.canvas.getBoundingClientRect();
    this.canvas.width = Math.max(1, Math.round(r.width * dpr));
    this.canvas.height = Math.max(1, Math.round(r.height * dpr));
    if (this.image && !this._fitted) {
      this._fitted = true;
      this.fit();
    }
    this.requestRedraw();
  }

  _local(ev) {
    const r = this.canvas.getBoundingClientRect();
    return { x: ev.clientX - r.left, y: ev.clientY - r.top };
  }

  _toScreen = (p) => this.view.toScreen(p);

  /** The label with its yaw replaced by its arrow's image angle (for drawing and hit-testing). */
  _onScreen(label) {
    return { ...label, yaw: this.yawMap.toImage(label.u, label.v, label.yaw) };
  }

  _bind() {
    const c = this.canvas;
    c.style.touchAction = "none";
    c.addEventListener("pointerdown", (ev) => this._down(ev));
    c.addEventListener("pointermove", (ev) => this._move(ev));
    c.addEventListener("pointerup", (ev) => this._up(ev));
    c.addEventListener("pointercancel", () => {
      this._gesture = null;
      this.requestRedraw();
    });
    c.addEventListener("contextmenu", (ev) => ev.preventDefault());
    c.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      this.view.zoomAt(Math.exp(-ev.deltaY * 0.0015), this._local(ev));
      this.requestRedraw();
    }, { passive: false });
    window.addEventListener("keydown", (ev) => {
      if (ev.key === " " && ev.target === document.body) this._spaceDown = true;
    });
    window.addEventListener("keyup", (ev) => {
      if (ev.key === " ") this._spaceDown = false;
    });
  }

  _down(ev) {
    if (!this.image) return;
    this.canvas.setPointerCapture(ev.pointerId);
    const at = this._local(ev);
    const img = this.view.toImage(at);
    const base = { start: at, startImg: img, last: at, moved: false };
    if (ev.button === 1 || ev.button === 2 || this._spaceDown) {
      this._gesture = { ...base, type: "pan" };
      return;
    }
    const selected = this.labels.filter((l) => this.selection.has(l.id));
    const tipHit = selected.find((l) => {
      const tip = arrowTip(this._onScreen(l), this._toScreen, ARROW_PX);
      return Math.hypot(tip.x - at.x, tip.y - at.y) <= HIT_PX * 0.75;
    });
    if (tipHit) {
      const angle0 = this.yawMap.toImage(tipHit.u, tipHit.v, tipHit.yaw);
      this._gesture = { ...base, type: "turn", anchor: tipHit, ids: selected.map((l) => l.id), angle0, dyaw: 0 };
      return;
    }
    const hit = hitTest(this.labels, at, this._toScreen, HIT_PX);
    if (hit) {
      if (!this.selection.has(hit.id) || ev.shiftKey) this.selection = this.intents.onSelect([hit.id], ev.shiftKey) ?? this.selection;
      const ids = [...this.selection];
      this._gesture = { ...base, type: "move", ids, du: 0, dv: 0 };
      return;
    }
    if (ev.shiftKey) this._gesture = { ...base, type: "box", current: img };
    else if (ev.altKey || ev.ctrlKey) this._gesture = { ...base, type: "lasso", points: [img] };
    else this._gesture = { ...base, type: "place", current: img };
  }

  _move(ev) {
    const g = this._gesture;
    if (!g) return;
    const at = this._local(ev);
    if (Math.hypot(at.x - g.start.x, at.y - g.start.y) > DRAG_PX) g.moved = true;
    const img = this.view.toImage(at);
    if (g.type === "pan") {
      this.view.panBy(at.x - g.last.x, at.y - g.last.y);
    } else if (g.type === "move") {
      g.du = img.u - g.startImg.u;
      g.dv = img.v - g.startImg.v;
    } else if (g.type === "turn") {
      const s = this._toScreen(g.anchor);
      const yaw = this.yawMap.fromImage(g.anchor.u, g.anchor.v, Math.atan2(at.y - s.y, at.x - s.x));
      g.dyaw = wrapAngle(yaw - g.anchor.yaw); // world-yaw change, applied to the whole selection
    } else if (g.type === "lasso") {
      g.points.push(img);
    } else {
      g.current = img;
    }
    g.last = at;
    this.requestRedraw();
  }

  _up(ev) {
    const g = this._gesture;
    this._gesture = null;
    if (!g) return;
    const img = this.view.toImage(this._local(ev));
    if (g.type === "pan") this.intents.onViewChange?.();
    else if (g.type === "move" && g.moved) this.intents.onMove(g.ids, g.du, g.dv);
    else if (g.type === "turn" && g.moved) this.intents.onTurn(g.ids, g.dyaw);
    else if (g.type === "box") this.intents.onSelect(selectInBox(this.labels, g.startImg, img), false);
    else if (g.type === "lasso") this.intents.onSelect(selectInPolygon(this.labels, g.points), false);
    else if (g.type === "place") {
      const yaw = g.moved ? this._dragYaw(g.startImg, img) : this.defaultYaw;
      this.intents.onPlace({ u: g.startImg.u, v: g.startImg.v, yaw, dragged: g.moved });
    }
    this.requestRedraw();
  }

  /** World yaw of a drag from `from` to `to` (image pixels). */
  _dragYaw(from, to) {
    return this.yawMap.fromImage(from.u, from.v, yawFromDrag(from, to));
  }

  _draw() {
    const ctx = this.ctx;
    const dpr = window.devicePixelRatio || 1;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#111827";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.image) return;
    const v = this.view;
    ctx.setTransform(dpr * v.scale, 0, 0, dpr * v.scale, dpr * v.tx, dpr * v.ty);
    ctx.imageSmoothingEnabled = v.scale < 2;
    // pixel centres are integers: the image's pixel (0, 0) covers [-0.5, 0.5]
    ctx.drawImage(this.image, -0.5, -0.5);
    if (this.showDepth && this.depth) {
      ctx.globalAlpha = 0.55;
      ctx.drawImage(this.depth, -0.5, -0.5, this.image.naturalWidth, this.image.naturalHeight);
      ctx.globalAlpha = 1;
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const g = this._gesture;
    for (const label of this.labels) {
      let shown = label;
      if (g && this.selection.has(label.id)) {
        if (g.type === "move") shown = { ...label, u: label.u + g.du, v: label.v + g.dv };
        if (g.type === "turn") shown = { ...label, yaw: wrapAngle(label.yaw + g.dyaw) };
      }
      this._marker(shown, this.selection.has(label.id), this.outcomes.get(label.id));
    }
    this._gestureOverlay(g);
  }

  _marker(label, selected, outcome) {
    const ctx = this.ctx;
    const style = label.look?.style ?? STYLE[label.status] ?? STYLE.accepted; // look: a suggestion on arrival (arrival.js)
    const s = this._toScreen(label);
    const angle = this.yawMap.toImage(label.u, label.v, label.yaw);
    const tip = arrowTip({ ...label, yaw: angle }, this._toScreen, ARROW_PX);
    const r = label.kind === "place" ? 8 : 9;
    ctx.save();
    if (label.look) ctx.globalAlpha = label.look.alpha;
    if (selected) {
      ctx.lineWidth = 6;
      ctx.strokeStyle = "rgba(255,255,255,0.85)";
      this._shape(label, s, r);
      ctx.stroke();
    }
    ctx.setLineDash(style.dash);
    ctx.lineWidth = 2.5;
    ctx.strokeStyle = style.stroke;
    ctx.fillStyle = style.fill;
    this._shape(label, s, r);
    ctx.fill();
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.moveTo(s.x, s.y);
    ctx.lineTo(tip.x, tip.y);
    ctx.stroke();
    const a = angle;
    ctx.beginPath();
    ctx.moveTo(tip.x, tip.y);
    ctx.lineTo(tip.x - 7 * Math.cos(a - 0.5), tip.y - 7 * Math.sin(a - 0.5));
    ctx.lineTo(tip.x - 7 * Math.cos(a + 0.5), tip.y - 7 * Math.sin(a + 0.5));
    ctx.closePath();
    ctx.fillStyle = style.stroke;
    ctx.fill();
    if (label.status === "rejected") {
      ctx.beginPath();
      ctx.moveTo(s.x - 6, s.y - 6);
      ctx.lineTo(s.x + 6, s.y + 6);
      ctx.moveTo(s.x + 6, s.y - 6);
      ctx.lineTo(s.x - 6, s.y + 6);
      ctx.stroke();
    }
    if (outcome) {
      ctx.font = "bold 14px system-ui, sans-serif";
      ctx.fillStyle = outcome.success ? "#22c55e" : "#ef4444";
      ctx.strokeStyle = "#000";
      ctx.lineWidth = 3;
      const mark = outcome.success ? "✓" : "✗";
      ctx.strokeText(mark, s.x + 10, s.y - 10);
      ctx.fillText(mark, s.x + 10, s.y - 10);
    }
    if (label.look) drawBadge(ctx, label.look, s);
    ctx.restore();
  }

  _shape(label, s, r) {
    const ctx = this.ctx;
    ctx.beginPath();
    if (label.kind === "place") ctx.rect(s.x - r, s.y - r, 2 * r, 2 * r);
    else ctx.arc(s.x, s.y, r, 0, 2 * Math.PI);
  }

  _gestureOverlay(g) {
    if (!g || !g.moved) return;
    const ctx = this.ctx;
    ctx.save();
    ctx.strokeStyle = "#facc15";
    ctx.lineWidth = 1.5;
    ctx.setLineDash([5, 4]);
    if (g.type === "box") {
      const a = this._toScreen(g.startImg);
      const b = this._toScreen(g.current);
      ctx.strokeRect(a.x, a.y, b.x - a.x, b.y - a.y);
    } else if (g.type === "lasso") {
      ctx.beginPath();
      g.points.forEach((p, i) => {
        const s = this._toScreen(p);
        if (i === 0) ctx.moveTo(s.x, s.y);
        else ctx.lineTo(s.x, s.y);
      });
      ctx.closePath();
      ctx.stroke();
    } else if (g.type === "place") {
      ctx.setLineDash([]);
      this._marker({ u: g.startImg.u, v: g.startImg.v, yaw: this._dragYaw(g.startImg, g.current), status: "accepted", kind: "pick" }, false, null);
    }
    ctx.restore();
  }
}
