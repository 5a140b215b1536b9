// The labels of one scan, kept in step with the server. Every change is sent at once (labels are
// saved as they are made), in order, retried while the network is down, and recorded for undo.

import { ApiError } from "./api.js";

const RETRY_MS = [500, 1000, 2000, 4000, 8000];
const FIELDS = ["kind", "u", "v", "yaw", "status", "source", "grid_index"];

const pick = (label) => Object.fromEntries(FIELDS.filter((f) => label[f] !== undefined && label[f] !== null).map((f) => [f, label[f]]));

export class LabelStore extends EventTarget {
  /** @param {{api, scanId, onError: (err) => void, onOffline: (waiting: number) => void}} options */
  constructor({ api, scanId, onError, onOffline }) {
    super();
    this.api = api;
    this.scanId = scanId;
    this.onError = onError ?? (() => {});
    this.onOffline = onOffline ?? (() => {});
    this.labels = new Map();
    this._aliases = new Map(); // id of a deleted-then-restored label -> its new id
    this._chain = Promise.resolve();
    this.pending = 0;
  }

  list() {
    return [...this.labels.values()];
  }

  get(id) {
    return this.labels.get(this.resolve(id)) ?? null;
  }

  resolve(id) {
    while (this._aliases.has(id)) id = this._aliases.get(id);
    return id;
  }

  async load() {
    const rows = await this.api.get(`/api/scans/${this.scanId}/labels`);
    this.labels = new Map(rows.map((l) => [l.id, l]));
    this._emit();
  }

  /** Reload from the server once nothing of ours is in flight (another labeller changed something). */
  refresh() {
    return this._enqueue(() => this.load());
  }

  /** Wait for every change sent so far. */
  idle() {
    return this._chain;
  }

  /**
   * Apply one change: create new labels, update fields of existing ones, remove some.
   * Local state changes at once (except the ids of created labels); the server follows in order.
   * @param {{create?: object[], update?: object[], remove?: Array}} change
   * @returns {Promise<{before: Array, after: Array}>} the undo record
   */
  change({ create = [], update = [], remove = [] }) {
    const before = [];
    const after = [];
    const updates = [];
    for (const u of update) {
      const cur = this.get(u.id);
      if (!cur) continue;
      const next = { ...cur, ...u, id: cur.id };
      before.push({ ...cur });
      after.push(next);
      this.labels.set(cur.id, next);
      updates.push({ ...u, id: cur.id });
    }
    const removed = [];
    for (const id of remove) {
      const cur = this.get(id);
      if (!cur) continue;
      before.push({ ...cur });
      after.push(null);
      this.labels.delete(cur.id);
      removed.push(cur.id);
    }
    this._emit();
    return this._enqueue(async () => {
      if (updates.length) await this._send(() => this.api.patch("/api/labels", { labels: updates }));
      if (removed.length) await this._send(() => this.api.post("/api/labels/delete", { ids: removed }));
      if (create.length) {
        const made = await this._send(() =>
          create.length === 1
            ? this.api.post(`/api/scans/${this.scanId}/labels`, create[0]).then((l) => [l])
            : this.api.post(`/api/scans/${this.scanId}/labels/bulk`, { labels: create }),
        );
        for (const l of made) {
          this.labels.set(l.id, l);
          before.push(null);
          after.push({ ...l });
        }
        this._emit();
      }
      return { before, after };
    });
  }

  /** Bring the labels from the `from` states to the `to` states of an undo record. */
  restore(from, to) {
    const create = [];
    const update = [];
    const remove = [];
    const restoredFrom = [];
    for (let i = 0; i < from.length; i++) {
      const a = from[i];
      const b = to[i];
      if (a && !b) remove.push(a.id);
      else if (!a && b) {
        create.push(pick(b));
        restoredFrom.push(b.id);
      } else if (a && b) {
        update.push({ id: a.id, u: b.u, v: b.v, yaw: b.yaw, status: b.status });
      }
    }
    const createdBefore = new Set(this.labels.keys());
    return this.change({ create, update, remove }).then((record) => {
      const made = record.after.filter((l) => l && !createdBefore.has(l.id));
      made.forEach((l, i) => this._aliases.set(restoredFrom[i], l.id));
      return record;
    });
  }

  _enqueue(fn) {
    this.pending += 1;
    this._emit();
    const run = this._chain.then(fn);
    this._chain = run.catch(() => {}).finally(() => {
      this.pending -= 1;
      this._emit();
    });
    return run;
  }

  /** Send one request; retry while offline; on a server error reload the server's truth and rethrow. */
  async _send(fn) {
    for (let attempt = 0; ; attempt++) {
      try {
        const result = await fn();
        if (attempt > 0) this.onOffline(0);
        return result;
      } catch (err) {
        if (err instanceof ApiError && err.offline) {
          this.onOffline(this.pending);
          await new Promise((r) => setTimeout(r, RETRY_MS[Math.min(attempt, RETRY_MS.length - 1)]));
          continue;
        }
        this.onError(err);
        try {
          await this.load();
        } catch {
          /* the reload failing is reported by the next change */
        }
        throw err;
      }
    }
  }

  _emit() {
    this.dispatchEvent(new Event("change"));
  }
}
