// The labelling queue and the scan's lease: take the next scan, open one by id (a reload, a recent
// submission), skip, submit, renew the lease while the labeller works, tell the server when a scan is
// shown and left; the robot's outcomes of recent submissions as they come in.

import { ApiError } from "../api.js";
import { YawMapper } from "../camera2d.js";
import { hideEmptyQueue, showEmptyQueue } from "../emptyqueue.js";
import { prettyKey } from "../keymap.js";
import { LabelStore } from "../labels.js";
import { SkipList } from "../queue.js";
import { askSubmit } from "../ui.js";

export const LEASE_RENEW_MS = 120_000; // the scan's lease is renewed this often while the labeller works on it
const RECENT = 8; // recent submissions listed
const FINISHED = ["succeeded", "failed", "done", "completed"];

export class QueueHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    this.api = app.api;
    this.skipped = new SkipList(); // scans passed over with Skip
    this.worked = false; // a labeller action since the lease was last renewed
    this._asking = false; // the unreviewed-suggestions question is open
    this._leasedAt = 0; // Date.now() of the last lease (the server's lease lasts 10 minutes)
    setInterval(() => this.renewLease().catch((err) => app.notifyError(err)), LEASE_RENEW_MS / 4);
    window.addEventListener("beforeunload", () => this.leave(true));
  }

  actions() {
    return {
      "scan.submit": () => this.submit(),
      "scan.skip": () => this.skip(),
    };
  }

  onLive(event) {
    const scan = this.state.scan;
    const here = scan && String(event.scan_id) === String(scan.id);
    if (event.type === "scan.created") {
      this.updateQueueCount();
      if (!scan) this.app.run(() => this.nextScan());
    } else if (event.type === "labels.changed" && here && event.by !== this.state.me.name) {
      const by = event.by ?? "someone else";
      this.state.labels.refresh().then(() => this.app.notify(`labels changed by ${by}`, "info")).catch(() => {});
    } else if (event.type === "job.updated") {
      this._onJob(event).catch((err) => this.app.notifyError(err));
    }
  }

  /** Show the next scan of the queue (or `leased`, already taken from it). */
  async nextScan(leased = undefined) {
    const scan = leased === undefined ? await this._takeFromQueue() : leased;
    this.updateQueueCount();
    if (!scan) {
      await this.leave();
      this._clearScan();
      showEmptyQueue();
      this.app.notify("no scan waiting: new scans appear here by themselves", "info");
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
        this.app.notify(text, "warn", 12000);
      } else if (err instanceof ApiError && err.status === 404) {
        this.app.notify(`scan ${id} no longer exists: here is the next scan`, "warn", 12000);
      } else {
        this.app.notifyError(err);
      }
      return false;
    }
  }

  async openScan(scan) {
    const { app, state } = this;
    if (state.scan && String(state.scan.id) !== String(scan.id)) await this.leave();
    const image = await this.api.image(`/api/scans/${scan.id}/rgb`);
    history.replaceState(null, "", `${location.pathname}${location.search}#scan=${scan.id}`);
    const labels = new LabelStore({
      api: this.api,
      scanId: scan.id,
      onError: (err) => app.notifyError(err),
      onOffline: (waiting) => state.set({ offline: waiting }),
    });
    labels.addEventListener("change", () => state.touch("labels"));
    await labels.load();
    state.set({ scan, kind: scan.kind === "place" ? "place" : "pick", labels, selection: new Set(), depth: false });
    app.canvas.yawMap = new YawMapper(scan.camera);
    state.set({ grid: app.gridTool.create(scan, labels) });
    app.undo.clear();
    app.canvas.depth = null;
    hideEmptyQueue(); // before the image is fitted: the canvas is back in the layout
    app.canvas.setImage(image);
    this._recentEntry(scan);
    if (app.ring.open) app.ring.hide();
    this._leasedAt = Date.now();
    this.worked = false;
    await this.event("shown");
    state.set({ shown: scan.id }); // the scan is fully shown
    await app.orientation.offerFace();
  }

  /** Give this scan back and take another waiting one (scans passed over come back last). */
  async skip() {
    const current = this.state.scan;
    if (!current) return this.nextScan();
    await this.state.labels.idle(); // the changes made here land while the scan is still ours
    this.skipped.pass(current.id);
    await this.api.post(`/api/scans/${current.id}/release`, {});
    const scan = await this._takeFromQueue();
    if (scan && String(scan.id) === String(current.id)) {
      this.state.set({ scan });
      this.app.notify("no other scan is waiting: this one stays", "info");
      return;
    }
    await this.nextScan(scan);
  }

  /**
   * Submit the scan. With suggestions not reviewed yet, ask first (in the page): accept all and
   * submit, submit as is, or go back. The question does not hold up the labeller's action queue.
   */
  async submit() {
    const { scan, labels, keymap } = this.state;
    await labels.idle();
    const unreviewed = labels.list().filter((l) => l.status === "suggested").length;
    if (!unreviewed) return this.send();
    if (this._asking) return;
    this._asking = true;
    const keys = { accept: keymap.keyFor("grid.accept_all"), asis: keymap.keyFor("scan.submit") };
    askSubmit(document.querySelector("#submit-dialog"), { count: unreviewed, keys }).then((choice) => {
      this._asking = false;
      if (!choice || String(this.state.scan?.id) !== String(scan.id)) return; // the scan object may be refreshed meanwhile
      this.app.run(async () => {
        if (choice === "accept") await this.app.actions["grid.accept_all"]();
        await this.send();
      });
    });
  }

  /** Send the accepted labels to the robot and move on to the next scan. */
  async send() {
    const { scan, labels } = this.state;
    await labels.idle();
    const n = labels.list().filter((l) => l.status === "accepted").length;
    const res = await this.api.post(`/api/scans/${scan.id}/submit`, {});
    this.app.notify(`sent ${n} label(s) to the robot (job ${res.job_id})`, "ok");
    this._recentEntry({ ...scan, job: { id: res.job_id, status: "queued", results: [] } });
    await this.nextScan();
  }

  /** Keep the scan's lease while the labeller works on it; an idle page lets it run out. */
  async renewLease() {
    const scan = this.state.scan;
    if (!scan || scan.status !== "new" || !this.worked || Date.now() - this._leasedAt < LEASE_RENEW_MS) return;
    this.worked = false;
    this._leasedAt = Date.now();
    try {
      const leased = await this.api.post(`/api/scans/${scan.id}/lease`, {});
      if (this.state.scan === scan) this.state.set({ scan: { ...scan, lease_expires_at: leased.lease_expires_at } });
    } catch (err) {
      if (err instanceof ApiError && err.status === 409) {
        const skip = prettyKey(this.state.keymap.keyFor("scan.skip"));
        const text = `your lease on scan ${scan.id} ran out and someone else took it: press ${skip} for another scan`;
        this.app.notify(text, "error", 30000);
      } else if (!(err instanceof ApiError && err.offline)) throw err;
    }
  }

  /** Tell the server the scan was shown / left / its tools changed (annotations per minute per condition). */
  event(type) {
    return this.api.post(`/api/scans/${this.state.scan.id}/events`, { type, tools: this._tools() }).catch((err) => this.app.notifyError(err));
  }

  async leave(unloading = false) {
    const scan = this.state.scan;
    if (!scan) return;
    const body = { type: "left", tools: this._tools() };
    await this.api.post(`/api/scans/${scan.id}/events`, body, { keepalive: unloading }).catch(() => {});
  }

  async updateQueueCount() {
    try {
      const waiting = await this.api.get("/api/scans?status=new");
      this.state.set({ waiting: waiting.length });
    } catch {
      /* informational only */
    }
  }

  _tools() {
    return { grid: this.state.grid?.enabled ?? true, orient: this.state.orient };
  }

  /** Lease the queue's next scan, scans passed over last; null when none waits. */
  async _takeFromQueue() {
    const scan = await this.api.post("/api/queue/next", this.skipped.body());
    this.skipped.served(scan?.id);
    return scan;
  }

  _clearScan() {
    this.state.set({ scan: null, shown: null, labels: null, grid: null, selection: new Set() });
    this.app.canvas.image = null;
    history.replaceState(null, "", `${location.pathname}${location.search}`);
  }

  async _onJob(event) {
    const scan = await this.api.get(`/api/scans/${event.scan_id}`);
    const entry = this._recentEntry(scan);
    if (entry && FINISHED.includes(scan.job?.status)) {
      this.app.notify(`scan ${scan.id}: robot ${entry.ok}/${entry.total} picks ok`, entry.ok === entry.total ? "ok" : "warn");
    }
    if (this.state.scan && String(scan.id) === String(this.state.scan.id)) this.state.set({ scan });
  }

  /** Add or refresh the scan's entry among the recent submissions; null when it has no job yet. */
  _recentEntry(scan) {
    const recent = [...this.state.recent];
    let i = recent.findIndex((r) => String(r.scan_id) === String(scan.id));
    if (i < 0) {
      if (!scan.job) return null;
      recent.unshift({ scan_id: scan.id });
      i = 0;
    }
    const results = scan.job?.results ?? [];
    const entry = {
      ...recent[i],
      job_id: scan.job?.id,
      status: scan.job?.status ?? "queued",
      ok: results.filter((r) => r.success).length,
      total: results.length,
    };
    recent[i] = entry;
    this.state.set({ recent: recent.slice(0, RECENT) });
    return entry;
  }
}
