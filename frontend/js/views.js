// The page around the canvas, rendered from the AppState: every state change marks what it touches,
// and one animation frame renders all of it (and the canvas) at once. Views only read the state; a
// click on something they draw carries a data- attribute that the input handler acts on.

import { renderArrivalLegend } from "./arrival.js";
import { gridOverlay } from "./gridoverlay.js";
import { warningsInDoubt } from "./gridwarnings.js";
import { prettyKey } from "./keymap.js";
import { renderOutbox } from "./offline.js";
import { outcomeText, outcomesOf, renderRecent } from "./submissions.js";
import { renderHelp, renderToolbar, showToggles } from "./ui.js";

const $ = (sel) => document.querySelector(sel);

/** Which parts of the page each state field shows up in. */
const PARTS = {
  me: ["user"],
  keymap: ["keys", "face", "toggles", "arrival"],
  remapping: ["keys", "toggles"],
  scan: ["scan", "canvas", "face", "regions"],
  shown: ["scan"],
  labels: ["status", "canvas", "regions", "arrival", "offline"],
  grid: ["status", "canvas", "toggles"],
  arrival: ["status", "canvas", "arrival"],
  selection: ["status", "canvas", "regions"],
  kind: ["status", "toggles"],
  orient: ["status", "face", "toggles"],
  queued: ["status"],
  recent: ["recent"],
  waiting: ["queue"],
  live: ["conn"],
  offline: ["offline"],
  help: ["help"],
  depth: ["canvas", "toggles"],
};

export class Views {
  /** @param {{state: AppState, canvas: AnnotatorCanvas, face: FaceIndicator, regions?: RegionList}} o */
  constructor({ state, canvas, face, regions = null }) {
    this.state = state;
    this.canvas = canvas;
    this.face = face;
    this.regions = regions;
    this._overlayOf = null; // [grid, camera] the canvas's grid lines were projected for
    this._dirty = new Set(Object.values(PARTS).flat());
    this._frame = null;
    state.addEventListener("change", (ev) => {
      for (const key of ev.detail.keys) for (const part of PARTS[key] ?? []) this._dirty.add(part);
      this._request();
    });
    this._request();
  }

  /** True while a render is waiting for its animation frame. */
  get dirty() {
    return this._frame !== null;
  }

  _request() {
    this._frame ??= requestAnimationFrame(() => {
      this._frame = null;
      const parts = this._dirty;
      this._dirty = new Set();
      for (const part of parts) this[`_${part}`]();
    });
  }

  _user() {
    const me = this.state.me;
    $("#user").textContent = me ? `${me.name} (${me.role})` : "";
  }

  _keys() {
    if (!this.state.keymap) return;
    renderToolbar($("#toolbar"), this.state.keymap, { except: ["Scan"] });
    renderToolbar($("#scanbar"), this.state.keymap, { only: ["Scan"] }); // Submit always in view
    const query = ($("#help-search")?.value ?? "").trim().toLowerCase();
    renderHelp($("#help-table"), this.state.keymap, this.state.remapping, query);
  }

  _scan() {
    const { scan, shown } = this.state;
    if (shown !== null && String(scan?.id) !== String(shown)) return; // the next scan is still loading
    $("#scan-info").textContent = scan && shown !== null
      ? `scan ${scan.id} · cell ${scan.cell ?? "—"} · ${scan.product?.name ?? "no product"} · ${scan.kind} task · ${scan.status}`
      : "no scan";
    $("#outcome").textContent = outcomeText(scan?.job);
    document.body.dataset.scan = shown === null ? "" : String(shown);
  }

  _status() {
    const { grid, selection, kind, orient } = this.state;
    const labels = this.state.labelList();
    const count = (s) => labels.filter((l) => l.status === s).length;
    const d = document.body.dataset;
    d.accepted = String(count("accepted"));
    d.suggested = String(count("suggested"));
    d.rejected = String(count("rejected"));
    d.pending = String(this.state.pending);
    d.grid = grid?.grid ? grid.grid.counts.join("x") : "";
    $("#counts").textContent = `${d.accepted} accepted · ${d.suggested} suggested · ${d.rejected} rejected · ${selection.size} selected`;
    $("#mode").textContent = `${kind} labels · grid ${grid?.enabled ?? true ? "on" : "off"} · auto-orientation ${orient ? "on" : "off"}`;
    const g = grid?.grid;
    $("#grid-info").textContent = g
      ? `grid ${g.counts.join("×")}, steps ${g.steps.map((s) => (s * 1000).toFixed(0)).join("×")} mm`
      : "grid: place 3 labels (first two in one row)";
    const warnings = g ? warningsInDoubt(grid.warnings, grid.suggestions) : [];
    $("#grid-warnings").replaceChildren(
      ...warnings.map((w) => Object.assign(document.createElement("li"), { textContent: `⚠ ${w}` })),
    );
    const notices = [g && grid.notice, this.state.arrival?.noticeText()].filter(Boolean);
    $("#grid-notice").textContent = notices.join(" · ");
    $("#grid-notice").dataset.arrival = this.state.arrival?.noticeKind() ?? "";
  }

  _canvas() {
    const { scan, selection, depth } = this.state;
    const c = this.canvas;
    c.labels = this.state.arrival ? this.state.arrival.decorate(this.state.labelList()) : this.state.labelList();
    c.selection = selection;
    c.outcomes = outcomesOf(scan, c.labels);
    c.showDepth = depth && Boolean(c.depth);
    const grid = this.state.grid?.grid ?? null;
    if (this._overlayOf?.[0] !== grid || this._overlayOf?.[1] !== scan?.camera) {
      c.gridCells = gridOverlay(grid, scan?.camera);
      this._overlayOf = [grid, scan?.camera];
    }
    $("#view").dataset.depth = c.showDepth ? "on" : "off";
    c.drawNow();
  }

  _regions() {
    const labels = this.state.labelList();
    this.regions?.render(labels, this.state.selection, outcomesOf(this.state.scan, labels));
  }

  _toggles() {
    const { grid, kind, depth, orient } = this.state;
    const on = (value) => ({ on: value, text: value ? "on" : "off" });
    showToggles(document, {
      "grid.mode": on(grid?.enabled ?? true),
      "label.kind": { on: kind === "place", text: kind },
      "view.depth": on(depth),
      "orient.mode": on(orient),
    });
  }

  _arrival() {
    renderArrivalLegend($("#arrival-legend"), this.state.arrival, this.state.labelList(), this.state.keymap);
  }

  _face() {
    const key = prettyKey(this.state.keymap?.keyFor("orient.ring"));
    this.face.show(this.state.scan?.product, this.state.orient, key).catch(() => {});
  }

  _recent() {
    renderRecent($("#recent"), this.state.recent);
  }

  _queue() {
    const n = this.state.waiting;
    // scans this labeller can take next (not the changes waiting for the server: the banner counts those)
    $("#queue").textContent = n === null ? "" : `${n} ${n === 1 ? "scan" : "scans"} to take`;
  }

  _conn() {
    const live = this.state.live;
    $("#conn").dataset.state = live ? "live" : "down";
    $("#conn").textContent = live === null ? "connecting…" : live ? "live" : "reconnecting…";
  }

  _offline() {
    const outbox = this.state.labels?.outbox;
    renderOutbox($("#offline"), { scanId: outbox?.scanId, offline: Boolean(outbox?.offline), entries: outbox?.list() ?? [] });
  }

  _help() {
    $("#help").hidden = !this.state.help;
  }
}
