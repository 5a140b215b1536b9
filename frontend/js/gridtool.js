// The grid tool: manual labels are seeds; after AUTO_SEEDS of them the server infers the grid and
// its suggestions become "suggested" labels on the server; edits of the grid re-render them.

import * as gm from "./gridmath.js";
import { freshSuggestions, minSpacing, wrapAngle } from "./geometry2d.js";

export const AUTO_SEEDS = 3; // suggestions appear by themselves after this many seeds
export const MOVE_M = 0.005; // metres per translate press
export const TURN_RAD = (2 * Math.PI) / 180; // grid rotation per press
export const YAW_RAD = (15 * Math.PI) / 180; // suggestion yaw turn per press
export const STEP_M = 0.002; // metres per grow/shrink press
const REMOTE_SAVE_MS = 300; // ms: a burst of grid edits is saved to the server once

export class GridTool extends EventTarget {
  /**
   * @param {{api, store, scan, kind: () => string, record: (name, rec, stateBefore, stateAfter) => void,
   *   clockwise: (u, v) => number}} o  clockwise: +1 when a larger world yaw turns an arrow clockwise on screen
   */
  constructor({ api, store, scan, kind, record, clockwise }) {
    super();
    this.api = api;
    this.store = store;
    this.scan = scan;
    this.kind = kind;
    this.record = record;
    this.clockwise = clockwise ?? (() => 1);
    this.enabled = true;
    this.grid = null;
    this.suggestions = [];
    this.yawOffset = 0;
    this.warnings = [];
    this._storageKey = `pickgrid.grid.${scan.id}`;
    this._restore();
  }

  /** Manual labels in the order they were made: the seeds. */
  seeds() {
    return this.store
      .list()
      .filter((l) => l.source !== "grid" && l.status !== "rejected" && l.kind === this.kind())
      .map((l) => ({ u: l.u, v: l.v, yaw: l.yaw }));
  }

  suggested() {
    return this.store.list().filter((l) => l.status === "suggested");
  }

  /** Called after every manual label; refreshes the suggestions once there are enough seeds. */
  async onManualLabel() {
    if (this.enabled && this.seeds().length >= AUTO_SEEDS) await this.suggest();
  }

  async suggest() {
    const seeds = this.seeds();
    if (seeds.length < 2) throw new Error("place at least 2 labels (the first two in one row) first");
    const res = await this.api.post(`/api/scans/${this.scan.id}/grid/suggest`, { seeds });
    this.yawOffset = 0;
    await this._show(res, "grid suggestions");
  }

  /** Apply a pure grid edit (gridmath) and re-render on the server. */
  _needGrid() {
    if (!this.grid) throw new Error("no grid yet: place 3 labels or press generate");
  }

  async edit(name, fn) {
    this._needGrid();
    const next = fn(this.grid);
    const res = await this.api.post(`/api/scans/${this.scan.id}/grid/render`, { grid: next, snap: false });
    await this._show(res, name);
  }

  move(dir) {
    this._needGrid();
    const vec = gm.screenMove(this.grid, this.suggestions, dir, MOVE_M);
    return this.edit("move grid", (g) => gm.translateGrid(g, vec));
  }

  rotate(clockwise) {
    this._needGrid();
    const sign = gm.clockwiseSign(this.grid, this.suggestions) * (clockwise ? 1 : -1);
    return this.edit("rotate grid", (g) => gm.rotateGrid(g, sign * TURN_RAD));
  }

  step(k, grow) {
    return this.edit("grid step", (g) => gm.changeStep(g, k, grow ? STEP_M : -STEP_M));
  }

  count(k, add) {
    return this.edit(add ? "add row/column" : "remove row/column", (g) => gm.changeCount(g, k, add ? 1 : -1));
  }

  /** Turn every suggestion's yaw by YAW_RAD, clockwise or not as seen on screen. */
  async turnYaw(clockwise) {
    const before = this.state();
    const first = this.suggested()[0];
    const sign = first ? this.clockwise(first.u, first.v) : 1;
    const d = (clockwise ? YAW_RAD : -YAW_RAD) * sign;
    this.yawOffset = wrapAngle(this.yawOffset + d);
    const update = this.suggested().map((l) => ({ id: l.id, yaw: wrapAngle(l.yaw + d) }));
    const rec = await this.store.change({ update });
    this.record("turn suggestions", rec, before, this.state());
    this._save();
  }

  /** The name a new template is offered under: the product and the grid's size. */
  templateName() {
    this._needGrid();
    return `${this.scan.product?.name ?? `scan ${this.scan.id}`} ${this.grid.counts.join("x")}`;
  }

  async saveTemplate(name) {
    this._needGrid();
    const trimmed = String(name ?? "").trim();
    if (!trimmed) throw new Error("a template needs a name");
    return this.api.post("/api/grids", { name: trimmed, scan_id: this.scan.id, grid: this.grid });
  }

  /** Apply the newest template of this scan's product (else the newest of any) to this scan. */
  async loadTemplate() {
    const product = this.scan.product_id ?? this.scan.product?.id;
    let templates = product != null ? await this.api.get(`/api/grids?latest=1&product_id=${product}`) : [];
    if (!templates?.length) templates = await this.api.get("/api/grids?latest=1");
    if (!templates?.length) throw new Error("no saved grid template yet");
    const res = await this.api.post(`/api/scans/${this.scan.id}/grid/apply`, { template_id: templates[0].id });
    this.yawOffset = 0;
    await this._show(res, `template ${templates[0].name ?? templates[0].id}`);
    return templates[0];
  }

  /** Remove every suggestion and forget the grid. */
  async clear() {
    const before = this.state();
    const rec = await this.store.change({ remove: this.suggested().map((l) => l.id) });
    this.grid = null;
    this.suggestions = [];
    this.record("clear grid", rec, before, this.state());
    this._save();
    this._emit();
  }

  /** Replace the suggested labels by the response's suggestions (cells already labelled are skipped). */
  async _show(res, name) {
    const before = this.state();
    this.grid = res.grid;
    this.suggestions = res.suggestions ?? [];
    this.warnings = res.warnings ?? [];
    const kept = this.store.list().filter((l) => l.status !== "suggested");
    const radius = Math.max(4, 0.45 * Math.min(minSpacing(this.suggestions), 200));
    const fresh = freshSuggestions(this.suggestions, kept, radius);
    const create = fresh.map((s) => ({
      kind: this.kind(),
      u: s.u,
      v: s.v,
      yaw: wrapAngle(s.yaw + this.yawOffset),
      status: "suggested",
      source: "grid",
      grid_index: s.index,
    }));
    const rec = await this.store.change({ remove: this.suggested().map((l) => l.id), create });
    this.record(name, rec, before, this.state());
    this._save();
    this._emit();
  }

  /** Everything of the tool an undo must put back: the grid, its suggestions, the yaw turned onto them. */
  state() {
    return { grid: this.grid, suggestions: this.suggestions, yawOffset: this.yawOffset, warnings: this.warnings };
  }

  /** Put a state() back (undo/redo). */
  setState(state) {
    this.grid = state?.grid ?? null;
    this.suggestions = state?.suggestions ?? [];
    this.yawOffset = state?.yawOffset ?? 0;
    this.warnings = state?.warnings ?? [];
    this._save();
    this._emit();
  }

  _save() {
    try {
      if (this.grid) localStorage.setItem(this._storageKey, JSON.stringify({ grid: this.grid, suggestions: this.suggestions, yawOffset: this.yawOffset }));
      else localStorage.removeItem(this._storageKey);
    } catch {
      /* storage full or disabled: the labels themselves are on the server */
    }
    this._saveRemote();
  }

  /** Keep the grid on the server too (batched), so another browser can carry on editing it. */
  _saveRemote() {
    clearTimeout(this._remoteTimer);
    this._remoteTimer = setTimeout(() => {
      const body = { grid: this.grid, yaw_offset: this.yawOffset };
      this.api.put(`/api/scans/${this.scan.id}/grid`, body).catch(() => {
        /* the labels are saved; losing the grid object only costs a "generate" */
      });
    }, REMOTE_SAVE_MS);
  }

  /** This browser's copy first, else the grid the server kept for the scan (edited elsewhere). */
  _restore() {
    try {
      const saved = JSON.parse(localStorage.getItem(this._storageKey) ?? "null");
      if (saved?.grid) {
        Object.assign(this, { grid: saved.grid, suggestions: saved.suggestions ?? [], yawOffset: saved.yawOffset ?? 0 });
        return;
      }
    } catch {
      /* ignore a corrupt entry */
    }
    const remote = this.scan.grid_state;
    if (remote?.grid) {
      const suggestions = this.suggested().map((l) => ({ u: l.u, v: l.v, yaw: l.yaw, index: l.grid_index }));
      Object.assign(this, { grid: remote.grid, suggestions, yawOffset: remote.yaw_offset ?? 0 });
    }
  }

  _emit() {
    this.dispatchEvent(new Event("change"));
  }
}
