// The annotator: signs in, takes scans from the queue, wires the canvas, labels, grid tool, keys,
// ring view and live events together. Every labeller action is an entry of ACTIONS, reachable by
// its key (remappable) and by its button.

import { Api, ApiError, describeDetail } from "./api.js";
import { AnnotatorCanvas } from "./canvas.js";
import { GridTool } from "./gridtool.js";
import { LabelStore } from "./labels.js";
import { ACTIONS, KeyMap, keyFromEvent, prettyKey } from "./keymap.js";
import { FaceIndicator, RingPanel } from "./ring.js";
import { YawMapper } from "./camera2d.js";
import { UndoStack } from "./undo.js";
import { LiveEvents } from "./ws.js";
import { moveLabels, turnLabels } from "./geometry2d.js";
import { SkipList } from "./queue.js";
import { askName, renderHelp, renderToolbar, Toasts } from "./ui.js";

const TURN_RAD = (15 * Math.PI) / 180; // per press of turn-selected
const ZOOM_STEP = 1.25;
const LEASE_RENEW_MS = 120_000; // the scan's lease is renewed this often while the labeller works on it
const TOKEN_KEY = "pickgrid.token";
const ORIENT_KEY = "pickgrid.orient"; // "off" when the labeller switched auto-orientation off
const OVERLAY_ACTIONS = new Set(["view.help", "label.deselect", "orient.ring", "orient.mode"]); // keys that work over an overlay

const $ = (sel) => document.querySelector(sel);

class App {
  constructor() {
    this.toasts = new Toasts($("#toasts"));
    this.keymap = new KeyMap();
    this.undo = new UndoStack();
    this.scan = null;
    this.store = null;
    this.grid = null;
    this.selection = new Set();
    this.kind = "pick";
    this.orientEnabled = localStorage.getItem(ORIENT_KEY) !== "off";
    this._faceLater = new Set(); // products whose offered ring view the labeller closed without choosing
    this.recent = [];
    this.skipped = new SkipList(); // scans passed over with Skip
    this._queue = Promise.resolve();
    this._queued = 0;
    this._capture = null; // action being remapped
    this._worked = false; // a labeller action since the lease was last renewed
    this._leasedAt = 0; // Date.now() of the last lease (the server's lease lasts 10 minutes)
  }

  async start() {
    const token = this._token();
    if (!token) return this._showSignIn();
    this.api = new Api({ token });
    try {
      this.me = await this.api.get("/api/me");
    } catch (err) {
      if (err.status === 401) {
        localStorage.removeItem(TOKEN_KEY);
        return this._showSignIn("that token was not accepted");
      }
      this.me = { name: "?", role: "?", keymap: null };
      this.notifyError(err);
    }
    this.keymap = new KeyMap(this.me.keymap);
    $("#user").textContent = `${this.me.name} (${this.me.role})`;
    this._buildUi();
    this._connectLive();
    const wanted = new URLSearchParams(location.hash.slice(1)).get("scan");
    if (!wanted || !(await this.reopenScan(wanted))) await this.nextScan();
  }

  _token() {
    const params = new URLSearchParams(location.search);
    const fromUrl = params.get("token");
    if (fromUrl) {
      localStorage.setItem(TOKEN_KEY, fromUrl);
      params.delete("token");
      const rest = params.toString();
      history.replaceState(null, "", `${location.pathname}${rest ? `?${rest}` : ""}${location.hash}`);
      return fromUrl;
    }
    return localStorage.getItem(TOKEN_KEY);
  }

  _showSignIn(message = "") {
    const form = $("#signin");
    form.hidden = false;
    $("#signin-message").textContent = message;
    form.addEventListener("submit", (ev) => {
      ev.preventDefault();
      localStorage.setItem(TOKEN_KEY, $("#signin-token").value.trim());
      location.reload();
    });
  }

  // ---------------------------------------------------------------- UI wiring

  _buildUi() {
    $("#app").hidden = false;
    this.canvas = new AnnotatorCanvas($("#view"), {
      onPlace: (p) => this.run(() => this.placeLabel(p)),
      onSelect: (ids, additive) => this.select(ids, additive),
      onMove: (ids, du, dv) => this.run(() => this.changeLabels("move", { update: moveLabels(this._labels(ids), du, dv) })),
      onTurn: (ids, dyaw) => this.run(() => this.changeLabels("turn", { update: turnLabels(this._labels(ids), dyaw) })),
    });
    this.ring = new RingPanel({ root: $("#ring"), api: this.api, notify: (m, k) => this.toasts.show(m, k) });
    this.face = new FaceIndicator({ root: $("#face"), ring: this.ring });
    this.ring.addEventListener("face", (ev) => this._faceChosen(ev.detail));
    this.ring.addEventListener("close", () => {
      if (this.ring.root.dataset.offer === "yes" && this.ring.product) this._faceLater.add(String(this.ring.product.id));
    });
    $("#ring-close").addEventListener("click", () => this.ring.hide());
    this._renderKeys();
    document.addEventListener("click", (ev) => {
      const button = ev.target.closest("[data-action]");
      if (button) {
        button.blur(); // keys go to the annotator, not to the last button clicked
        this.dispatch(button.dataset.action);
      }
      const remap = ev.target.closest("[data-remap]");
      if (remap) this._startRemap(remap.dataset.remap);
    });
    $("#keymap-reset").addEventListener("click", () => this.run(() => this._saveKeymap(new KeyMap())));
    document.addEventListener("keydown", (ev) => this._onKey(ev));
    window.addEventListener("beforeunload", () => this._leave(true));
    setInterval(() => this._renewLease().catch((err) => this.notifyError(err)), LEASE_RENEW_MS / 4);
    this._status();
  }

  _renderKeys() {
    renderToolbar($("#toolbar"), this.keymap);
    renderHelp($("#help-table"), this.keymap, this._capture);
    if (this.face) this._showFace();
  }

  _onKey(ev) {
    if (ev.target.closest?.("input, textarea, select")) return;
    const key = keyFromEvent(ev);
    if (!key) return;
    if (this._capture) {
      ev.preventDefault();
      const action = this._capture;
      this._capture = null;
      if (key === "Escape") this._renderKeys();
      else this.run(() => this._remap(action, key));
      return;
    }
    const action = this.keymap.actionFor(key);
    if (!action) return;
    ev.preventDefault();
    const overlay = !$("#help").hidden || this.ring.open;
    if (overlay && !OVERLAY_ACTIONS.has(action)) return; // the scan is hidden: do not edit it blindly
    this.dispatch(action);
  }

  _startRemap(action) {
    this._capture = action;
    this._renderKeys();
  }

  async _remap(action, key) {
    const next = new KeyMap(this.keymap.toJSON());
    const displaced = next.remap(action, key);
    await this._saveKeymap(next);
    const moved = displaced ? `; ${displaced} now on ${prettyKey(next.keyFor(displaced))}` : "";
    this.toasts.show(`${action} on ${prettyKey(key)}${moved}`, "ok");
  }

  async _saveKeymap(next) {
    await this.api.put("/api/me/keymap", { keymap: next.toJSON() });
    this.keymap = next;
    this._renderKeys();
  }

  _connectLive() {
    this.live = new LiveEvents(this.api.wsUrl());
    this.live.addEventListener("status", (ev) => {
      $("#conn").dataset.state = ev.detail ? "live" : "down";
      $("#conn").textContent = ev.detail ? "live" : "reconnecting…";
      if (ev.detail && this.store) this.store.refresh().catch(() => {});
    });
    this.live.addEventListener("event", (ev) => this._onLive(ev.detail));
  }

  _onLive(event) {
    const here = this.scan && String(event.scan_id) === String(this.scan.id);
    if (event.type === "scan.created") {
      this._updateQueueCount();
      if (!this.scan) this.run(() => this.nextScan());
    } else if (event.type === "labels.changed" && here && event.by !== this.me.name) {
      this.store.refresh().then(() => this.toasts.show(`labels changed by ${event.by ?? "someone else"}`, "info")).catch(() => {});
    } else if (event.type === "job.updated") {
      this._onJob(event).catch((err) => this.notifyError(err));
    } else if (event.type === "product.updated" && String(this.scan?.product?.id) === String(event.product_id)) {
      // someone chose a face for this scan's product: show it without waiting for the next scan
      this.api.get(`/api/products/${event.product_id}`).then((product) => this._faceChosen(product)).catch(() => {});
    }
  }

  async _onJob(event) {
    const scan = await this.api.get(`/api/scans/${event.scan_id}`);
    const entry = this._recentEntry(scan);
    if (entry && ["succeeded", "failed", "done", "completed"].includes(scan.job?.status)) {
      this.toasts.show(`scan ${scan.id}: robot ${entry.ok}/${entry.total} picks ok`, entry.ok === entry.total ? "ok" : "warn");
    }
    if (this.scan && String(scan.id) === String(this.scan.id)) {
      this.scan = scan;
      this._showOutcomes(scan);
    }
    this._renderRecent();
  }

  _recentEntry(scan) {
    let entry = this.recent.find((r) => String(r.scan_id) === String(scan.id));
    if (!entry) {
      if (!scan.job) return null;
      entry = { scan_id: scan.id };
      this.recent.unshift(entry);
      this.recent.length = Math.min(this.recent.length, 8);
    }
    const results = scan.job?.results ?? [];
    Object.assign(entry, {
      job_id: scan.job?.id,
      status: scan.job?.status ?? "queued",
      ok: results.filter((r) => r.success).length,
      total: results.length,
    });
    return entry;
  }

  _renderRecent() {
    const list = $("#recent");
    list.replaceChildren(
      ...this.recent.map((r) => {
        const li = document.createElement("li");
        const b = document.createElement("button");
        b.textContent = `scan ${r.scan_id}: ${r.status}${r.total ? ` ${r.ok}/${r.total} ok` : ""}`;
        b.addEventListener("click", () => this.run(() => this.openScanById(r.scan_id)));
        li.append(b);
        return li;
      }),
    );
  }

  _showOutcomes(scan) {
    this.canvas.outcomes = new Map((scan.job?.results ?? []).filter((r) => r.label_id != null).map((r) => [r.label_id, r]));
    const results = scan.job?.results ?? [];
    $("#outcome").textContent = scan.job
      ? `robot: ${scan.job.status}${results.length ? `, ${results.filter((r) => r.success).length}/${results.length} picks ok` : ""}`
      : "";
    this.canvas.requestRedraw();
  }

  async _updateQueueCount() {
    try {
      const waiting = await this.api.get("/api/scans?status=new");
      $("#queue").textContent = `${waiting.length} waiting`;
    } catch {
      /* informational only */
    }
  }

  // ---------------------------------------------------------------- scans

  /** Give this scan back and take another waiting one (scans passed over come back last). */
  async _skip() {
    const current = this.scan;
    if (!current) return this.nextScan();
    await this.store.idle(); // the changes made here land while the scan is still ours
    this.skipped.pass(current.id);
    await this.api.post(`/api/scans/${current.id}/release`, {});
    const scan = await this._takeFromQueue();
    if (scan && String(scan.id) === String(current.id)) {
      this.scan = scan;
      this.toasts.show("no other scan is waiting: this one stays", "info");
      return;
    }
    await this.nextScan(scan);
  }

  /** Lease the queue's next scan, scans passed over last; null when none waits. */
  async _takeFromQueue() {
    const scan = await this.api.post("/api/queue/next", this.skipped.body());
    this.skipped.served(scan?.id);
    return scan;
  }

  /** Show the next scan of the queue (or `leased`, already taken from it). */
  async nextScan(leased = undefined) {
    const scan = leased === undefined ? await this._takeFromQueue() : leased;
    this._updateQueueCount();
    if (!scan) {
      await this._leave();
      this._clearScan();
      this.toasts.show("no scan waiting: new scans appear here by themselves", "info");
      return;
    }
    await this.openScan(scan);
  }

  /** Lease scan `id` and show it; on 409 (someone else holds it) say so and stay. */
  async openScanById(id) {
    await this.openScan(await this.api.post(`/api/scans/${id}/lease`, {}));
  }

  /** After a reload: lease the scan in the URL again. @returns {Promise<boolean>} false: take the queue's next */
  async reopenScan(id) {
    try {
      await this.openScanById(id);
      return true;
    } catch (err) {
      if (err instanceof ApiError && err.status === 409) {
        const text = `scan ${id} is being labelled by someone else now (your lease on it ran out): here is the next scan`;
        this.toasts.show(text, "warn", 12000);
      } else if (err instanceof ApiError && err.status === 404) {
        this.toasts.show(`scan ${id} no longer exists: here is the next scan`, "warn", 12000);
      } else {
        this.notifyError(err);
      }
      return false;
    }
  }

  async openScan(scan) {
    if (this.scan && String(this.scan.id) !== String(scan.id)) await this._leave();
    const image = await this.api.image(`/api/scans/${scan.id}/rgb`);
    this.scan = scan;
    this.kind = scan.kind === "place" ? "place" : "pick";
    history.replaceState(null, "", `${location.pathname}${location.search}#scan=${scan.id}`);
    this.store = new LabelStore({
      api: this.api,
      scanId: scan.id,
      onError: (err) => this.notifyError(err),
      onOffline: (waiting) => this._offline(waiting),
    });
    this.store.addEventListener("change", () => this._labelsChanged());
    await this.store.load();
    this.grid = new GridTool({
      api: this.api,
      store: this.store,
      scan,
      kind: () => this.kind,
      record: (name, rec, before, after) => this.undo.push({ name, rec, gridBefore: before, gridAfter: after }),
      clockwise: (u, v) => this.canvas.yawMap.clockwise(u, v),
    });
    this.grid.addEventListener("change", () => this._status());
    this.undo.clear();
    this.selection = new Set();
    this.canvas.yawMap = new YawMapper(scan.camera);
    this.canvas.depth = null;
    this.canvas.showDepth = false;
    this.canvas.setImage(image);
    this._showOutcomes(scan);
    this._recentEntry(scan);
    this._renderRecent();
    this._labelsChanged();
    if (this.ring.open) this.ring.hide();
    this._leasedAt = Date.now();
    this._worked = false;
    await this._event("shown");
    this._showScanInfo(); // sets body[data-scan]: the scan is fully shown
    await this._offerFace();
  }

  /** Keep the scan's lease while the labeller works on it; an idle page lets it run out. */
  async _renewLease() {
    const scan = this.scan;
    if (!scan || scan.status !== "new" || !this._worked || Date.now() - this._leasedAt < LEASE_RENEW_MS) return;
    this._worked = false;
    this._leasedAt = Date.now();
    try {
      const leased = await this.api.post(`/api/scans/${scan.id}/lease`, {});
      if (this.scan === scan) this.scan = { ...scan, lease_expires_at: leased.lease_expires_at };
    } catch (err) {
      if (err instanceof ApiError && err.status === 409) {
        const skip = prettyKey(this.keymap.keyFor("scan.skip"));
        this.toasts.show(`your lease on scan ${scan.id} ran out and someone else took it: press ${skip} for another scan`, "error", 30000);
      } else if (!(err instanceof ApiError && err.offline)) throw err;
    }
  }

  // ---------------------------------------------------------------- auto-orientation

  /** With auto-orientation on, a modelled product without a chosen face gets the ring view offered. */
  async _offerFace() {
    const product = this.scan?.product;
    this._showFace();
    if (!this.orientEnabled || !product?.has_model || product.requested_rotation != null) return;
    if (this._faceLater.has(String(product.id)) || this.ring.open) return;
    const later = prettyKey(this.keymap.keyFor("label.deselect"));
    const off = prettyKey(this.keymap.keyFor("orient.mode"));
    await this.ring.show(product, { offer: `${later}: later · ${off}: auto-orientation off` });
  }

  _showFace() {
    const key = prettyKey(this.keymap.keyFor("orient.ring"));
    this.face.show(this.scan?.product, this.orientEnabled, key).catch(() => {});
  }

  _faceChosen(product) {
    if (this.scan?.product && String(this.scan.product.id) === String(product.id)) {
      this.scan = { ...this.scan, product: { ...this.scan.product, ...product } };
    }
    this._showFace();
  }

  async _toggleOrient() {
    this.orientEnabled = !this.orientEnabled;
    localStorage.setItem(ORIENT_KEY, this.orientEnabled ? "on" : "off");
    this._status();
    if (this.orientEnabled) this._faceLater.clear();
    else if (this.ring.open && this.ring.root.dataset.offer === "yes") this.ring.hide();
    await this._event("tools");
    if (this.orientEnabled) await this._offerFace();
    else this._showFace();
  }

  _clearScan() {
    this.scan = null;
    this.store = null;
    this.grid = null;
    this.canvas.image = null;
    this.canvas.labels = [];
    this.canvas.requestRedraw();
    history.replaceState(null, "", `${location.pathname}${location.search}`);
    this._showScanInfo();
    this._status();
  }

  _showScanInfo() {
    const s = this.scan;
    $("#scan-info").textContent = s
      ? `scan ${s.id} · cell ${s.cell ?? "—"} · ${s.product?.name ?? "no product"} · ${s.kind} task · ${s.status}`
      : "no scan";
    document.body.dataset.scan = s ? String(s.id) : "";
  }

  async _leave(unloading = false) {
    if (!this.scan) return;
    const id = this.scan.id;
    await this.api.post(`/api/scans/${id}/events`, { type: "left", tools: this._tools() }, { keepalive: unloading }).catch(() => {});
  }

  _tools() {
    return { grid: this.grid?.enabled ?? true, orient: this.orientEnabled };
  }

  _event(type) {
    return this.api.post(`/api/scans/${this.scan.id}/events`, { type, tools: this._tools() }).catch((err) => this.notifyError(err));
  }

  // ---------------------------------------------------------------- labels

  _labels(ids) {
    return ids.map((id) => this.store.get(id)).filter(Boolean);
  }

  async placeLabel({ u, v, yaw }) {
    this.canvas.defaultYaw = yaw;
    this.select([], false);
    await this.changeLabels("place label", { create: [{ kind: this.kind, u, v, yaw, status: "accepted", source: "manual" }] });
    await this.grid.onManualLabel();
  }

  async changeLabels(name, change) {
    const rec = await this.store.change(change);
    const grid = this.grid.state(); // a label change leaves the grid tool as it is
    this.undo.push({ name, rec, gridBefore: grid, gridAfter: grid });
    return rec;
  }

  select(ids, additive) {
    if (!additive) this.selection = new Set(ids);
    else for (const id of ids) this.selection.has(id) ? this.selection.delete(id) : this.selection.add(id);
    this.canvas.selection = this.selection;
    this.canvas.requestRedraw();
    this._status();
  }

  _selected() {
    return this._labels([...this.selection]);
  }

  _labelsChanged() {
    const labels = this.store?.list() ?? [];
    const present = new Set(labels.map((l) => l.id));
    for (const id of [...this.selection]) if (!present.has(id)) this.selection.delete(id);
    this.canvas.labels = labels;
    this.canvas.selection = this.selection;
    this.canvas.requestRedraw();
    this._status();
  }

  _status() {
    const labels = this.store?.list() ?? [];
    const count = (s) => labels.filter((l) => l.status === s).length;
    const d = document.body.dataset;
    d.accepted = String(count("accepted"));
    d.suggested = String(count("suggested"));
    d.rejected = String(count("rejected"));
    d.pending = String((this.store?.pending ?? 0) + this._queued);
    d.grid = this.grid?.grid ? this.grid.grid.counts.join("x") : "";
    $("#counts").textContent = `${d.accepted} accepted · ${d.suggested} suggested · ${d.rejected} rejected · ${this.selection.size} selected`;
    $("#mode").textContent = `${this.kind} labels · grid ${this.grid?.enabled ?? true ? "on" : "off"} · auto-orientation ${this.orientEnabled ? "on" : "off"}`;
    const grid = this.grid?.grid;
    $("#grid-info").textContent = grid
      ? `grid ${grid.counts.join("×")}, steps ${grid.steps.map((s) => (s * 1000).toFixed(0)).join("×")} mm`
      : "grid: place 3 labels (first two in one row)";
    const warnings = grid ? this.grid.warnings : [];
    $("#grid-warnings").textContent = warnings.length ? `⚠ ${warnings[0]}${warnings.length > 1 ? ` (+${warnings.length - 1} more)` : ""}` : "";
    $("#grid-warnings").title = warnings.join("\n");
  }

  _offline(waiting) {
    const banner = $("#offline");
    banner.hidden = waiting === 0;
    banner.textContent = `connection lost: ${waiting} change(s) waiting, retrying…`;
  }

  notifyError(err) {
    const text = err instanceof ApiError ? `${err.status || "network"}: ${describeDetail(err.detail)}` : err.message;
    this.toasts.show(text, "error");
  }

  // ---------------------------------------------------------------- actions

  /** Run one labeller action after the previous ones, reporting its error. */
  run(fn) {
    this._worked = true;
    this._queued += 1;
    this._status();
    const job = this._queue.then(fn);
    this._queue = job
      .catch((err) => this.notifyError(err))
      .finally(() => {
        this._queued -= 1;
        this._status();
      });
    return job.catch(() => {});
  }

  dispatch(action) {
    const handler = this._handlers()[action];
    if (!handler) return;
    this.run(async () => {
      if (!this.scan && !action.startsWith("view.") && action !== "scan.skip") throw new Error("no scan open");
      await handler();
    });
  }

  _handlers() {
    const g = () => this.grid;
    const setStatus = (labels, status, name) =>
      labels.length ? this.changeLabels(name, { update: labels.map((l) => ({ id: l.id, status })) }) : null;
    const deleteSelected = async () => {
      const ids = [...this.selection];
      if (!ids.length) throw new Error("nothing selected: click a label, or shift-drag a box");
      this.select([], false);
      await this.changeLabels("delete", { remove: ids });
    };
    const turnSelected = (clockwise) => {
      const labels = this._selected();
      if (!labels.length) throw new Error("nothing selected to turn");
      const sign = this.canvas.yawMap.clockwise(labels[0].u, labels[0].v) * (clockwise ? 1 : -1);
      return this.changeLabels("turn", { update: turnLabels(labels, sign * TURN_RAD) });
    };
    return {
      "grid.suggest": () => g().suggest(),
      "grid.up": () => g().move({ u: 0, v: -1 }),
      "grid.down": () => g().move({ u: 0, v: 1 }),
      "grid.left": () => g().move({ u: -1, v: 0 }),
      "grid.right": () => g().move({ u: 1, v: 0 }),
      "grid.rotate_cw": () => g().rotate(true),
      "grid.rotate_ccw": () => g().rotate(false),
      "grid.yaw_cw": () => g().turnYaw(true),
      "grid.yaw_ccw": () => g().turnYaw(false),
      "grid.grow_1": () => g().step(0, true),
      "grid.shrink_1": () => g().step(0, false),
      "grid.grow_2": () => g().step(1, true),
      "grid.shrink_2": () => g().step(1, false),
      "grid.add_col": () => g().count(0, true),
      "grid.remove_col": () => g().count(0, false),
      "grid.add_row": () => g().count(1, true),
      "grid.remove_row": () => g().count(1, false),
      "grid.next": () => this._cycle(1),
      "grid.prev": () => this._cycle(-1),
      "grid.accept": () => setStatus(this._selected(), "accepted", "accept"),
      "grid.reject": () => setStatus(this._selected(), "rejected", "reject"),
      "grid.accept_all": () => setStatus(g().suggested(), "accepted", "accept all"),
      "grid.reject_all": () => setStatus(g().suggested(), "rejected", "reject all"),
      "grid.save_template": async () => {
        const name = await askName($("#name-dialog"), { title: "Save the grid as a template", value: g().templateName() });
        if (name === null) return; // cancelled
        const t = await g().saveTemplate(name);
        this.toasts.show(`grid saved as template "${t.name ?? name}"`, "ok");
      },
      "grid.load_template": async () => {
        const t = await g().loadTemplate();
        this.toasts.show(`template "${t.name ?? t.id}" loaded`, "ok");
      },
      "grid.clear": () => g().clear(),
      "grid.mode": () => {
        g().enabled = !g().enabled;
        this._status();
        return this._event("tools");
      },
      "label.delete": deleteSelected,
      "label.delete_alt": deleteSelected,
      "label.rotate_cw": () => turnSelected(true),
      "label.rotate_ccw": () => turnSelected(false),
      "label.kind": () => {
        this.kind = this.kind === "pick" ? "place" : "pick";
        this._status();
      },
      "label.deselect": () => {
        if (!$("#help").hidden) $("#help").hidden = true;
        else if (this.ring.open) this.ring.hide();
        else this.select([], false);
      },
      "edit.undo": () => this._undo(),
      "edit.redo": () => this._redo(),
      "view.zoom_in": () => this.canvas.zoom(ZOOM_STEP),
      "view.zoom_out": () => this.canvas.zoom(1 / ZOOM_STEP),
      "view.fit": () => this.canvas.fit(),
      "view.depth": () => this._toggleDepth(),
      "view.help": () => {
        $("#help").hidden = !$("#help").hidden;
      },
      "orient.ring": () => (this.ring.open ? this.ring.hide() : this.ring.show(this.scan.product)),
      "orient.mode": () => this._toggleOrient(),
      "scan.submit": () => this._submit(),
      "scan.skip": () => this._skip(),
    };
  }

  _cycle(direction) {
    const sugs = this.grid.suggested().sort((a, b) => {
      const ai = a.grid_index ?? [0, 0];
      const bi = b.grid_index ?? [0, 0];
      return ai[0] - bi[0] || ai[1] - bi[1] || a.v - b.v || a.u - b.u;
    });
    if (!sugs.length) throw new Error("no suggestions to step through");
    const current = sugs.findIndex((l) => this.selection.has(l.id));
    const next = current < 0 ? (direction > 0 ? 0 : sugs.length - 1) : (current + direction + sugs.length) % sugs.length;
    this.select([sugs[next].id], false);
  }

  async _undo() {
    const entry = this.undo.undo();
    if (!entry) throw new Error("nothing to undo");
    await this.store.restore(entry.rec.after, entry.rec.before);
    this.grid.setState(entry.gridBefore);
    this.toasts.show(`undid ${entry.name}`, "info");
  }

  async _redo() {
    const entry = this.undo.redo();
    if (!entry) throw new Error("nothing to redo");
    await this.store.restore(entry.rec.before, entry.rec.after);
    this.grid.setState(entry.gridAfter);
    this.toasts.show(`redid ${entry.name}`, "info");
  }

  async _toggleDepth() {
    if (!this.canvas.depth) this.canvas.depth = await this.api.image(`/api/scans/${this.scan.id}/depth.png?view=color`);
    this.canvas.showDepth = !this.canvas.showDepth;
    $("#view").dataset.depth = this.canvas.showDepth ? "on" : "off";
    this.canvas.requestRedraw();
  }

  async _submit() {
    await this.store.idle();
    const n = this.store.list().filter((l) => l.status === "accepted").length;
    const res = await this.api.post(`/api/scans/${this.scan.id}/submit`, {});
    this.toasts.show(`sent ${n} label(s) to the robot (job ${res.job_id})`, "ok");
    const submitted = { ...this.scan, job: { id: res.job_id, status: "queued", results: [] } };
    this._recentEntry(submitted);
    this._renderRecent();
    await this.nextScan();
  }
}

const app = new App();
window.pickgrid = app;
app.start().catch((err) => app.notifyError(err));
