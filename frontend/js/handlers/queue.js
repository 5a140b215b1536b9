// The labelling queue and the scan's lease: take the next scan, open one by id (a reload, a recent
// submission), skip, submit, reopen the last submitted scan, renew the lease while the labeller
// works, tell the server when a scan is shown and left; the labeller's own recent submissions (kept
// on the server) with the robot's outcomes as they come in. While label changes wait for an
// unreachable server, submitting and changing scans are refused (the changes belong to this scan).

import { ApiError } from "../api.js";
import { YawMapper } from "../camera2d.js";
import { hideEmptyQueue, showEmptyQueue } from "../emptyqueue.js";
import { prettyKey } from "../keymap.js";
import { LabelStore } from "../labels.js";
import { SkipList } from "../queue.js";
import { askSubmit } from "../ui.js";

export const LEASE_RENEW_MS = 120_000; // the scan's lease is renewed this often while the labeller works on it
const RECENT = 8; // recent submissions listed
const FINISHED = ["succeeded", "failed", "partly failed"];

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
    this._sent = new Set(); // ids of the scans this page submitted (their job.updated is no surprise)
    window.addEventListener("beforeunload", (ev) => {
      if (this.state.labels?.outbox.size) {
        ev.preventDefault(); // changes still waiting for the server would be lost
        ev.returnValue = "";
      }
      this.leave(true);
    });
    this.loadRecent();
  }

  actions() {
    return {
      "scan.submit": () => this.submit(),
      "scan.skip": () => this.skip(),
      "scan.reopen": () => this.reopenLast(),
    };
  }

  onLive(event) {
    const scan = this.state.scan;
    const here = scan && String(event.scan_id) === String(scan.id);
    if (event.type === "scan.created" || event.type === "scan.reopened") {
      this.updateQueueCount();
      if (event.type === "scan.reopened") this.loadRecent();
      if (!scan && event.type === "scan.created") this.app.run(() => this.nextScan());
    } else if (event.type === "labels.changed" && here) {
      // every change but the echo of this page's own writes: another labeller's, or this
      // labeller's in another tab, so that no tab shows a stale scan
      const other = event.by !== this.state.me.name;
      const shown = this.state.labels.remoteChange(event);
      if (other) shown.then(() => this.app.notify(`labels changed by ${event.by ?? "someone else"}`, "info")).catch(() => {});
      else shown.catch(() => {});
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
    if (this.state.scan && String(this.state.scan.id) !== String(id)) await this._refuseWhileWaiting("open another scan");
    await this.openScan(await this.api.post(`/api/scans/${id}/lease`, {}));
  }

  /**
   * Reopen the labeller's last submitted scan while no robot has taken its job: its job leaves
   * the queue, the scan opens with its labels, and the next submit sends it again (the scan being
   * worked on now stays leased and comes back after).
   */
  async reopenLast() {
    await this._refuseWhileWaiting("reopen the last scan");
    await this.loadRecent();
    const last = this.state.recent[0];
    if (!last) throw new Error("nothing submitted yet to reopen");
    if (last.outcome === "reopened") return this.openScanById(last.scan_id);
    const scan = await this.api.post(`/api/scans/${last.scan_id}/reopen`, {});
    this._sent.delete(String(scan.id)); // a later submit elsewhere is news again
    await this.openScan(scan);
    await this.loadRecent();
    this.app.notify(`scan ${scan.id} reopened: it left the robot's queue; correct it and submit again`, "ok", 6000);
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
    let parked = false;
    labels.outbox.addEventListener("change", () => {
      state.touch("offline");
      if (labels.outbox.offline) parked = true;
      else if (parked && labels.outbox.size === 0) {
        parked = false;
        app.notify(`connection back: every change to scan ${scan.id} is saved`, "ok");
      }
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
    await this._refuseWhileWaiting("skip"); // the changes made here land while the scan is still ours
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
    await this._refuseWhileWaiting("submit");
    const suggested = labels.list().filter((l) => l.status === "suggested");
    const unreviewed = suggested.length;
    const low = suggested.filter((l) => this.state.arrival?.isLow(l)).length;
    if (!unreviewed) return this.send();
    if (this._asking) return;
    this._asking = true;
    const keys = { accept: keymap.keyFor("grid.accept_all"), asis: keymap.keyFor("scan.submit") };
    askSubmit(document.querySelector("#submit-dialog"), { count: unreviewed, low, keys }).then((choice) => {
      this._asking = false;
      if (!choice || String(this.state.scan?.id) !== String(scan.id)) return; // the scan object may be refreshed meanwhile
      this.app.run(async () => {
        if (choice === "accept") await this.app.actions["grid.accept_all_low"](); // all, low-confidence too
        await this.send();
      });
    });
  }

  /** Send the accepted labels to the robot and move on to the next scan. */
  async send() {
    const { scan, labels } = this.state;
    await this._refuseWhileWaiting("submit");
    const n = labels.list().filter((l) => l.status === "accepted").length;
    this._sent.add(String(scan.id));
    try {
      const res = await this.api.post(`/api/scans/${scan.id}/submit`, {});
      this.app.notify(`sent ${n} label(s) to the robot (job ${res.job_id})`, "ok");
    } catch (err) {
      this._sent.delete(String(scan.id));
      throw err;
    }
    await this.loadRecent();
    await this.nextScan();
  }

  /**
   * Wait for this scan's label changes to land; refuse (throw, in words) while some still wait
   * for a server that cannot be reached: they belong to this scan and must land on it first.
   */
  async _refuseWhileWaiting(what) {
    const labels = this.state.labels;
    if (!labels) return;
    await labels.idle();
    const n = labels.waiting;
    if (n) {
      throw new Error(`cannot ${what} now: ${n} change${n === 1 ? "" : "s"} to scan ${labels.scanId} still wait for the server (connection lost). They are kept and sent when it is back; ${what} then.`);
    }
  }

  /** The labeller's own recent submissions from the server (they survive a reload). */
  async loadRecent() {
    try {
      this.state.set({ recent: await this.api.get(`/api/me/submissions?limit=${RECENT}`) });
    } catch {
      /* informational only; the next event or submit tries again */
    }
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

  /** How many scans this labeller could take next (not those other labellers hold). */
  async updateQueueCount() {
    try {
      const queue = await this.api.get("/api/queue");
      this.state.set({ waiting: queue.waiting });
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
    const entry = this.state.recent.find((r) => String(r.scan_id) === String(scan.id));
    if (entry) {
      await this.loadRecent();
      const now = this.state.recent.find((r) => String(r.scan_id) === String(scan.id));
      if (now && FINISHED.includes(now.outcome) && now.outcome !== entry.outcome) {
        const why = now.error ? `: ${now.error}` : "";
        this.app.notify(`scan ${scan.id}: robot ${now.outcome}, ${now.succeeded}/${now.picks} picks ok${why}`, now.outcome === "succeeded" ? "ok" : "warn", 8000);
      }
    }
    const open = this.state.scan;
    if (!open || String(scan.id) !== String(open.id)) return;
    this.state.set({ scan });
    if (scan.status !== "new" && open.status === "new" && !this._sent.has(String(scan.id))) {
      // submitted elsewhere (this labeller's other tab, or an admin): this page must not go on editing it
      this.app.notify(`scan ${scan.id} was submitted elsewhere (another tab, or an admin): here is the next scan`, "warn", 10000);
      this.app.run(() => this.nextScan(), { silent: true });
    }
  }
}
