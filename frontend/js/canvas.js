// The canvas view: draws the scan, the depth overlay and the labels (thin renderer, redraws
// batched into one animation frame), and turns pointer input into labelling intents.

import { drawBadge } from "./arrival.js";
import { YawMapper } from "./camera2d.js";
import { ViewTransform } from "./view.js";
import { hitTest, arrowTip, yawFromDrag, selectInBox, selectInPolygon, wrapAngle } from "./geometry2d.js";

const HIT_PX = 12; // CSS pixels around a marker that count as a hit
const ARROW_PX = 24; // CSS pixels from a marker's centre to its arrow tip
const DRAG_PX = 5; // CSS pixels of motion before a press becomes a drag

// Marks must read on light lids and dark ones: every stroke is laid over a light halo and a dark
// outline, and each state differs in more than colour (dash, fill, a cross, a ring).
const STYLE = {
  accepted: { stroke: "#22c55e", fill: "rgba(34,197,94,0.45)", dash: [] },
  suggested: { stroke: "#22d3ee", fill: "rgba(34,211,238,0.18)", dash: [5, 3] },
  rejected: { stroke: "#f43f5e", fill: "rgba(0,0,0,0)", dash: [3, 3] },
};
const HALO = "rgba(255,255,255,0.8)"; // under everything: reads on dark products
const OUTLINE = "rgba(0,0,0,0.9)"; // between halo and colour: reads on light products
const SELECTED = "#facc15"; // the selection ring
const GRID_LINE = "rgba(250,204,21,0.55)"; // the grid's cells

/** Stroke the current path three times: halo, dark outline, then the colour (dashed or not). */
function strokeReadable(ctx, colour, width, dash = []) {
  ctx.setLineDash([]);
  ctx.lineWidth = width + 4;
  ctx.strokeStyle = HALO;
  ctx.stroke();
  ctx.lineWidth = width + 2;
  ctx.strokeStyle = OUTLINE;
  ctx.stroke();
  ctx.setLineDash(dash);
  ctx.lineWidth = width;
  ctx.strokeStyle = colour;
  ctx.stroke();
  ctx.setLineDash([]);
}

const BODY_PX = 44; // CSS pixels of a mark's body sprite (shape, cross, selection ring, halo)
const ARROW_BOX = 2 * (ARROW_PX + 8); // CSS pixels of an arrow sprite, centred on the label
const ARROW_STEP = Math.PI / 90; // arrow sprites are drawn every 2 degrees

/** A mark's shape (circle: pick, square: place) of radius r around (x, y), as the current path. */
function shapePath(ctx, kind, x, y, r) {
  ctx.beginPath();
  if (kind === "place") ctx.rect(x - r, y - r, 2 * r, 2 * r);
  else ctx.arc(x, y, r, 0, 2 * Math.PI);
}

/** The body of a mark centred in a BODY_PX square: fill, readable outline, cross, selection ring. */
function drawBodySprite(ctx, kind, style, rejected, selected) {
  const c = BODY_PX / 2;
  const r = kind === "place" ? 8 : 9;
  if (selected) {
    shapePath(ctx, kind, c, c, r + 6);
    strokeReadable(ctx, SELECTED, 3.5);
  }
  shapePath(ctx, kind, c, c, r);
  ctx.fillStyle = style.fill;
  ctx.fill();
  strokeReadable(ctx, style.stroke, 2.5, style.dash);
  if (rejected) {
    const h = r + 3;
    ctx.beginPath();
    ctx.moveTo(c - h, c - h);
    ctx.lineTo(c + h, c + h);
    ctx.moveTo(c + h, c - h);
    ctx.lineTo(c - h, c + h);
    ctx.lineCap = "round";
    strokeReadable(ctx, style.stroke, 3);
  }
}

/** An arrow from the mark's edge out to ARROW_PX at image angle `angle`, centred in an ARROW_BOX square. */
function drawArrowSprite(ctx, style, angle) {
  const c = ARROW_BOX / 2;
  ctx.translate(c, c);
  ctx.rotate(angle);
  ctx.beginPath();
  ctx.moveTo(9, 0); // from the mark's edge: the body covers the rest
  ctx.lineTo(ARROW_PX, 0);
  strokeReadable(ctx, style.stroke, 2.5);
  ctx.beginPath();
  ctx.moveTo(ARROW_PX + 2, 0);
  ctx.lineTo(ARROW_PX - 7, -5);
  ctx.lineTo(ARROW_PX - 7, 5);
  ctx.closePath();
  ctx.lineJoin = "round";
  ctx.lineWidth = 5;
  ctx.strokeStyle = HALO;
  ctx.stroke();
  ctx.lineWidth = 2.5;
  ctx.strokeStyle = OUTLINE;
  ctx.stroke();
  ctx.fillStyle = style.stroke;
  ctx.fill();
}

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
    this.highlight = null; // id of the label the region list points at
    this.gridCells = { cells: [], outline: [] }; // the grid in image pixels (gridoverlay.js)
    this.defaultYaw = 0; // world yaw of a label placed without a drag
    this.yawMap = new YawMapper(null); // world yaw <-> image arrow angle
    this._gesture = null;
    this._spaceDown = false;
    this._redrawRequest = null;
    this._bind();
    new ResizeObserver(() => this._resize()).observe(canvas);
    this._resize();
  }

  /** Show a new scan's image; the zoom and pan carry over from the last scan when the images match in size. */
  setImage(image) {
    const previous = this.image;
    this.image = image;
    const same = previous && previous.naturalWidth === image.naturalWidth && previous.naturalHeight === image.naturalHeight;
    this.fitted = null;
    if (same && this._fitted) this.requestRedraw();
    else this.fit("image");
  }

  /**
   * Fit the tray (the labels and the grid, when there are any) into the view; `what` = "image" fits
   * the whole image. Fitting the tray again fits the whole image (the key toggles between the two).
   */
  fit(what = "tray") {
    if (!this.image) return;
    const r = this.canvas.getBoundingClientRect();
    const box = what === "tray" && this.fitted !== "tray" ? this._trayBox() : null;
    if (box) this.view.fitBox(box, r.width, r.height);
    else this.view.fit(this.image.naturalWidth, this.image.naturalHeight, r.width, r.height);
    this.fitted = box ? "tray" : "image";
    this._fitted = r.width > 0 && r.height > 0; // else the first resize fits again
    this.requestRedraw();
  }

  /** Image box {u0, v0, u1, v1} around the labels and grid cells, with a product's margin; null without any. */
  _trayBox() {
    const points = [...this.labels, ...this.gridCells.cells.flat()];
    if (points.length < 2) return null;
    const us = points.map((p) => p.u);
    const vs = points.map((p) => p.v);
    const pad = 40;
    return { u0: Math.min(...us) - pad, v0: Math.min(...vs) - pad, u1: Math.max(...us) + pad, v1: Math.max(...vs) + pad };
  }

  zoom(factor) {
    const r = this.canvas.getBoundingClientRect();
    this.view.zoomAt(factor, { x: r.width / 2, y: r.height / 2 });
    this.fitted = null;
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
      this.fit("image");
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
      this.fitted = null;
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
    if (g.type === "pan") {
      this.fitted = null;
      this.intents.onViewChange?.();
    }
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
    this._gridLines();
    const g = this._gesture;
    for (const label of this.labels) {
      let shown = label;
      if (g && this.selection.has(label.id)) {
        if (g.type === "move") shown = { ...label, u: label.u + g.du, v: label.v + g.dv };
        if (g.type === "turn") shown = { ...label, yaw: wrapAngle(label.yaw + g.dyaw) };
      }
      this._marker(shown, this.selection.has(label.id), this.outcomes.get(label.id));
      if (label.id === this.highlight) this._highlightRing(shown);
    }
    this._gestureOverlay(g);
  }

  /**
   * One label's mark: its body (shape, state, selection ring) and its arrow are sprites drawn once
   * per look and device pixel ratio, then blitted (the arrow turned), so 300 labels cost 600 blits
   * instead of thousands of halo/outline/colour strokes.
   */
  _marker(label, selected, outcome) {
    const ctx = this.ctx;
    const dpr = window.devicePixelRatio || 1;
    const status = label.status in STYLE ? label.status : "accepted";
    const look = label.look; // a suggestion on arrival or from a model (arrival.js): its own colours
    const style = look?.style ?? STYLE[status];
    const styleKey = look ? `${look.colour}:${look.low ? "low" : "high"}` : status;
    const s = this._toScreen(label);
    const angle = this.yawMap.toImage(label.u, label.v, label.yaw);
    const step = Math.round(wrapAngle(angle) / ARROW_STEP);
    const arrow = this._sprite(`arrow:${styleKey}:${step}`, dpr, ARROW_BOX, ARROW_BOX, (c) =>
      drawArrowSprite(c, style, step * ARROW_STEP),
    );
    const body = this._sprite(`body:${styleKey}:${label.kind}:${selected}`, dpr, BODY_PX, BODY_PX, (c) =>
      drawBodySprite(c, label.kind, style, status === "rejected", selected),
    );
    // blitted without rotation (a turned blit is ten times slower on a software canvas), on whole
    // device pixels (crisp)
    const at = (x, size) => Math.round((x - size / 2) * dpr) / dpr;
    if (look) ctx.globalAlpha = look.alpha;
    ctx.drawImage(body, at(s.x, BODY_PX), at(s.y, BODY_PX), BODY_PX, BODY_PX);
    ctx.drawImage(arrow, at(s.x, ARROW_BOX), at(s.y, ARROW_BOX), ARROW_BOX, ARROW_BOX);
    ctx.globalAlpha = 1;
    if (look) drawBadge(ctx, look, s);
    if (outcome) this._outcome(s, outcome);
  }

  /** A cached bitmap of w x h CSS pixels at `dpr`, drawn by `draw(ctx)` in CSS pixels. */
  _sprite(key, dpr, w, h, draw) {
    this._sprites ??= new Map();
    const full = `${key}@${dpr}`;
    let sprite = this._sprites.get(full);
    if (!sprite) {
      const off = new OffscreenCanvas(Math.ceil(w * dpr), Math.ceil(h * dpr));
      const c = off.getContext("2d");
      c.scale(dpr, dpr);
      draw(c);
      sprite = off.transferToImageBitmap(); // a bitmap blits without a snapshot of a canvas each time
      this._sprites.set(full, sprite);
    }
    return sprite;
  }

  /** The label the region list points at: a wide dashed ring. */
  _highlightRing(label) {
    const s = this._toScreen(label);
    this.ctx.save();
    this.ctx.beginPath();
    this.ctx.arc(s.x, s.y, 20, 0, 2 * Math.PI);
    strokeReadable(this.ctx, "#f0abfc", 2.5, [6, 4]);
    this.ctx.restore();
  }

  /** The robot's outcome beside the label: a green tick or a red cross. */
  _outcome(s, outcome) {
    const ctx = this.ctx;
    ctx.font = "bold 15px system-ui, sans-serif";
    ctx.fillStyle = outcome.success ? "#22c55e" : "#ef4444";
    ctx.strokeStyle = "#000";
    ctx.lineWidth = 3;
    const mark = outcome.success ? "✓" : "✗";
    ctx.strokeText(mark, s.x + 11, s.y - 11);
    ctx.fillText(mark, s.x + 11, s.y - 11);
  }

  /** The grid's cells (thin) and outline (thicker), under the labels. */
  _gridLines() {
    const { cells, outline } = this.gridCells;
    if (!cells.length) return;
    const ctx = this.ctx;
    ctx.save();
    ctx.beginPath();
    for (const quad of cells) this._polygon(quad);
    ctx.lineWidth = 1;
    ctx.strokeStyle = GRID_LINE;
    ctx.stroke();
    if (outline.length) {
      ctx.beginPath();
      this._polygon(outline);
      strokeReadable(ctx, "#facc15", 1.5, [8, 4]);
    }
    ctx.restore();
  }

  _polygon(points) {
    points.forEach((p, i) => {
      const s = this._toScreen(p);
      if (i === 0) this.ctx.moveTo(s.x, s.y);
      else this.ctx.lineTo(s.x, s.y);
    });
    this.ctx.closePath();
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
