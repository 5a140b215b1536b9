// The grid tool: manual labels are seeds; after AUTO_SEEDS of them the server infers the grid and
// its suggestions become "suggested" labels on the server; edits of the grid re-render them.
// The grid being edited lives on the scan (PUT /api/scans/{id}/grid), versioned: every write names
// the version it was based on, and when another browser wrote first the tool takes that grid over
// (and the labels with it) instead of overwriting it. No copy is kept in the browser.
// Suggestions on arrival (arrival.js) are suggested labels too: the grid's own suggestions
// supersede those at their sites, and leave the others where they are.

import * as gm from "./gridmath.js";
import { ApiError } from "./api.js";
import { isOfferLabel } from "./arrival.js";
import { freshSuggestions, minSpacing, wrapAngle } from "./geometry2d.js";

export const AUTO_SEEDS = 3; // suggestions appear by themselves after this many seeds
export const MOVE_M = 0.005; // metres per translate press
export const TURN_RAD = (2 * Math.PI) / 180; // grid rotation per press
export const YAW_RAD = (15 * Math.PI) / 180; // suggestion yaw turn per press
export const STEP_M = 0.002; // metres per grow/shrink press
const LEGACY_KEY = "pickgrid.grid."; // + scan id: where earlier versions kept a browser copy

export class GridTool extends EventTarget {
  /**
   * @param {{api, store, scan, kind: () => string, record: (name, rec, stateBefore, stateAfter) => void,
   *   clockwise: (u, v) => number}} o  clockwise: +1 when a larger world yaw turns an arrow clockwise on screen
   * Events: "change" (grid, suggestions or mode changed), "stale" (another browser's newer grid was taken over).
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
    this.notice = null; // what the suggestions rest on, e.g. "no depth: suggestions from the image alone"
    this.version = scan.grid_version ?? 0; // the scan's grid_version this tool's grid is
    this._adopt(scan.grid_state);
    try {
      localStorage.removeItem(LEGACY_KEY + scan.id); // a stale copy must never come back
    } catch {
      /* storage disabled */
    }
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

  /** The suggested labels the grid made (not those offered on arrival). */
  gridSuggested() {
    return this.suggested().filter((l) => !isOfferLabel(l));
  }

  /** Called after every manual label; refreshes the suggestions once there are enough seeds. */
  async onManualLabel() {
    if (this.enabled && this.seeds().length >= AUTO_SEEDS) await this.suggest();
  }

  async suggest() {
    const seeds = this.seeds();
    if (seeds.length < 2) throw new Error("place at least 2 labels (the first two in one row) first");
    const res = await this.api.post(`/api/scans/${this.scan.id}/grid/suggest`, { seeds });
    await this._show(res, "grid suggestions", 0);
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
    const yawOffset = wrapAngle(this.yawOffset + d);
    if (!(await this._commit(this.grid, yawOffset))) return;
    this.yawOffset = yawOffset;
    const update = this.suggested().map((l) => ({ id: l.id, yaw: wrapAngle(l.yaw + d) }));
    const rec = await this.store.change({ update });
    this.record("turn suggestions", rec, before, this.state());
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
    await this._show(res, `template ${templates[0].name ?? templates[0].id}`, 0);
    return templates[0];
  }

  /** Remove every suggestion and forget the grid. */
  async clear() {
    const before = this.state();
    if (!(await this._commit(null, this.yawOffset))) return;
    const rec = await this.store.change({ remove: this.suggested().map((l) => l.id) });
    this.grid = null;
    this.suggestions = [];
    this.record("clear grid", rec, before, this.state());
    this._emit();
  }

  /**
   * Replace the grid's suggested labels by the response's suggestions (cells already labelled are
   * skipped); a suggestion offered on arrival at the site of a new grid suggestion goes with them.
   */
  async _show(res, name, yawOffset = this.yawOffset) {
    const before = this.state();
    if (!(await this._commit(res.grid, yawOffset))) return;
    this.grid = res.grid;
    this.yawOffset = yawOffset;
    this.suggestions = res.suggestions ?? [];
    this.warnings = res.warnings ?? [];
    this.notice = res.notice ?? null;
    const kept = this.store.list().filter((l) => l.status !== "suggested");
    const radius = Math.max(4, 0.45 * Math.min(minSpacing(this.suggestions), 200));
    const fresh = freshSuggestions(this.suggestions, kept, radius);
    const offered = this.suggested().filter(isOfferLabel);
    const superseded = offered.filter((l) => fresh.some((s) => Math.hypot(s.u - l.u, s.v - l.v) < radius));
    const create = fresh.map((s) => ({
      kind: this.kind(),
      u: s.u,
      v: s.v,
      yaw: wrapAngle(s.yaw + this.yawOffset),
      status: "suggested",
      source: "grid",
      grid_index: s.index,
    }));
    const remove = [...this.gridSuggested(), ...superseded].map((l) => l.id);
    const rec = await this.store.change({ remove, create });
    this.record(name, rec, before, this.state());
    this._emit();
  }

  /** Everything of the tool an undo must put back: the grid, its suggestions, the yaw turned onto them. */
  state() {
    return {
      grid: this.grid,
      suggestions: this.suggestions,
      yawOffset: this.yawOffset,
      warnings: this.warnings,
      notice: this.notice,
    };
  }

  /**
   * Put a state() back (undo/redo), on the server too when its grid differs from the current one.
   * @returns {Promise<boolean>} false when another browser had changed the grid: its grid is shown instead
   */
  async setState(state) {
    const grid = state?.grid ?? null;
    const yawOffset = state?.yawOffset ?? 0;
    if ((grid !== this.grid || yawOffset !== this.yawOffset) && !(await this._commit(grid, yawOffset))) return false;
    this.grid = grid;
    this.suggestions = state?.suggestions ?? [];
    this.yawOffset = yawOffset;
    this.warnings = state?.warnings ?? [];
    this.notice = state?.notice ?? null;
    this._emit();
    return true;
  }

  /**
   * Write the grid to the scan, based on the version this tool holds: before the labels change, so
   * that a stale edit changes nothing. Offline, the edit goes on (the next write carries the grid).
   * @returns {Promise<boolean>} false: another browser wrote first, and this tool now shows its grid
   */
  async _commit(grid, yawOffset) {
    try {
      const body = { grid, yaw_offset: yawOffset, version: this.version };
      this.version = (await this.api.put(`/api/scans/${this.scan.id}/grid`, body)).grid_version;
      return true;
    } catch (err) {
      if (err instanceof ApiError && err.status === 409 && err.body?.current) {
        await this._takeOver(err.body.current);
        return false;
      }
      if (err instanceof ApiError && err.offline) return true;
      throw err;
    }
  }

  /** Another browser's grid ({grid_state, grid_version}) replaces ours, with the labels it made. */
  async _takeOver(current) {
    this.version = current.grid_version;
    await this.store.refresh();
    this._adopt(current.grid_state);
    this._emit();
    this.dispatchEvent(new Event("stale"));
  }

  /** Show a grid state as the server keeps it ({grid, yaw_offset} or null); its suggestions are the labels. */
  _adopt(saved) {
    this.grid = saved?.grid ?? null;
    this.yawOffset = saved?.yaw_offset ?? 0;
    this.warnings = [];
    this.notice = null;
    this.suggestions = this.gridSuggested().map((l) => ({ u: l.u, v: l.v, yaw: l.yaw, index: l.grid_index }));
  }

  _emit() {
    this.dispatchEvent(new Event("change"));
  }
}
