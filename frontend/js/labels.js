// The labels of one scan, kept in step with the server. Every change shows at once (a created
// label under a temporary id "new:<key>" until the server gives it its own) and goes to the
// server through this scan's Outbox (offline.js): in order, only to this scan, retried while the
// server cannot be reached, safe to send twice. Changes are recorded for undo.

import { ApiError } from "./api.js";
import { Outbox, clientKey, describePart } from "./offline.js";

const FIELDS = ["kind", "u", "v", "yaw", "status", "source", "grid_index"];
const ECHO_MS = 30_000; // how long a labels.changed of our own write is expected
const MAX_ECHOES = 200;

const pick = (label) => Object.fromEntries(FIELDS.filter((f) => label[f] !== undefined && label[f] !== null).map((f) => [f, label[f]]));
const isTemp = (id) => typeof id === "string" && id.startsWith("new:");
const echoKey = (action, ids) => `${action}:${ids.map(String).sort().join(",")}`;

export class LabelStore extends EventTarget {
  /**
   * @param {{api, scanId, onError: (err) => void, onOffline: (waiting: number) => void, retryMs?: number[]}} options
   *   onError: a refusal of a change whose action had already finished (it was made offline)
   */
  constructor({ api, scanId, onError, onOffline, retryMs }) {
    super();
    this.api = api;
    this.scanId = scanId;
    this.onError = onError ?? (() => {});
    this.onOffline = onOffline ?? (() => {});
    this.labels = new Map();
    this._aliases = new Map(); // temporary id, or id of a deleted-then-restored label -> its new id
    this._echoes = []; // {key, at}: labels.changed events our own writes will cause
    this._reload = false; // a refusal happened: take the server's labels once nothing waits
    this.outbox = new Outbox({ scanId, retryMs });
    this.outbox.addEventListener("change", () => {
      this.onOffline(this.outbox.offline ? this.outbox.size : 0);
      this._emit();
    });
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

  /** Requests not yet answered (for "settled"). */
  get pending() {
    return this.outbox.busy;
  }

  /** Changes waiting for the server while it cannot be reached (0 online). */
  get waiting() {
    return this.outbox.offline ? this.outbox.size : 0;
  }

  async load() {
    const rows = await this.api.get(`/api/scans/${this.scanId}/labels`);
    this.labels = new Map(rows.map((l) => [l.id, l]));
    this._emit();
  }

  /** Take the server's labels once every change of ours has landed (someone else changed them). */
  refresh() {
    this.outbox.retryNow();
    return this.outbox.push({ what: "reload", visible: false, retry: false, send: () => this.load() }).done;
  }

  /**
   * A labels.changed event for this scan: reload unless it is the echo of a write of ours (so a
   * second tab of the same labeller, or anyone else, is seen at once).
   * @param {{action: string, label_ids: number[]}} event
   */
  remoteChange(event) {
    return this.outbox.push({
      what: "reload",
      visible: false,
      retry: false,
      send: () => (this._takeEcho(echoKey(event.action, event.label_ids ?? [])) ? null : this.load()),
    }).done;
  }

  /** Resolves when every change has landed, or as soon as the server is found unreachable. */
  idle() {
    return this.outbox.idle();
  }

  /**
   * Apply one change: create new labels, update fields of existing ones, remove some. The labels
   * here change at once; the server follows in order (updates, removals, then creates).
   * @param {{create?: object[], update?: object[], remove?: Array}} change
   * @param {string} [name] what the labeller did, for the list of waiting changes
   * @returns {Promise<{before: Array, after: Array}>} the undo record, once the server has it or
   *   the server is found unreachable (the change then waits in the outbox); rejects on a refusal
   */
  change({ create = [], update = [], remove = [] }, name = "") {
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
    const created = create.map(({ was, ...item }) => {
      const key = clientKey();
      const local = { ...item, id: `new:${key}`, scan_id: this.scanId };
      if (was !== undefined) this._aliases.set(was, local.id);
      this.labels.set(local.id, local);
      const record = { ...local };
      before.push(null);
      after.push(record);
      return { item: { ...pick(item), client_key: key }, local, record };
    });
    this._emit();
    const ctx = { answered: false };
    const prefix = name ? `${name}: ` : "";
    const entries = [];
    if (updates.length) {
      entries.push(this._push(`${prefix}${describePart("update", updates)}`, ctx, () => this._sendUpdates(updates)));
    }
    if (removed.length) {
      entries.push(this._push(`${prefix}${describePart("remove", removed)}`, ctx, () => this._sendRemove(removed)));
    }
    if (created.length) {
      const items = created.map((c) => c.local);
      entries.push(this._push(`${prefix}${describePart("create", items)}`, ctx, () => this._sendCreate(created)));
    }
    return this.outbox.settled(entries).then(() => {
      ctx.answered = true;
      return { before, after };
    });
  }

  /** Bring the labels from the `from` states to the `to` states of an undo record. */
  restore(from, to, name = "") {
    const create = [];
    const update = [];
    const remove = [];
    for (let i = 0; i < from.length; i++) {
      const a = from[i];
      const b = to[i];
      if (a && !b) remove.push(a.id);
      else if (!a && b) create.push({ ...pick(b), was: b.id });
      else if (a && b) update.push({ id: a.id, u: b.u, v: b.v, yaw: b.yaw, status: b.status });
    }
    return this.change({ create, update, remove }, name);
  }

  /** Queue one request; a refusal reloads the server's labels once nothing else waits. */
  _push(what, ctx, send) {
    const entry = this.outbox.push({
      what,
      send: async (attempt) => {
        try {
          return await send(attempt);
        } catch (err) {
          if (!(err instanceof ApiError && err.offline)) this._refused(err, ctx);
          throw err;
        }
      },
    });
    return entry;
  }

  _refused(err, ctx) {
    if (ctx.answered) this.onError(err); // its action is long done: say it here
    if (this._reload) return;
    this._reload = true;
    this.outbox.push({
      what: "reload",
      visible: false,
      retry: false,
      send: () => {
        this._reload = false;
        return this.load();
      },
    });
  }

  async _sendUpdates(updates) {
    const labels = updates.map((u) => ({ ...u, id: this.resolve(u.id) })).filter((u) => !isTemp(u.id));
    if (!labels.length) return; // their creation was refused
    await this._echoed("updated", labels.map((l) => l.id), () => this.api.patch("/api/labels", { labels }));
  }

  /** Delete; labels already gone on the server (a retry whose first try landed) count as deleted. */
  async _sendRemove(removed) {
    let ids = removed.map((id) => this.resolve(id)).filter((id) => !isTemp(id));
    if (!ids.length) return;
    const send = () => this._echoed("deleted", ids, () => this.api.post("/api/labels/delete", { ids }));
    try {
      await send();
    } catch (err) {
      if (!(err instanceof ApiError && err.status === 404)) throw err;
      const there = new Set((await this.api.get(`/api/scans/${this.scanId}/labels`)).map((l) => l.id));
      ids = ids.filter((id) => there.has(id));
      if (ids.length) await send();
    }
  }

  /** Create (each with its client key, so a retry returns the same labels) and take the server's ids. */
  async _sendCreate(created) {
    const items = created.map((c) => c.item);
    const made =
      items.length === 1
        ? [await this.api.post(`/api/scans/${this.scanId}/labels`, items[0])]
        : await this.api.post(`/api/scans/${this.scanId}/labels/bulk`, { labels: items });
    this._expectEcho("created", made.map((l) => l.id));
    made.forEach((label, i) => {
      const { local, record } = created[i];
      this._aliases.set(local.id, label.id);
      record.id = label.id;
      const now = this.labels.get(local.id);
      if (!now) return; // deleted meanwhile: that delete is queued behind and resolves to label.id
      this.labels.delete(local.id);
      this.labels.set(label.id, now === local ? label : { ...label, ...pick(now), id: label.id });
    });
    this._emit();
  }

  _expectEcho(action, ids) {
    const now = Date.now();
    this._echoes = this._echoes.filter((e) => now - e.at < ECHO_MS).slice(-MAX_ECHOES);
    const echo = { key: echoKey(action, ids), at: now };
    this._echoes.push(echo);
    return echo;
  }

  /** Send a write whose labels.changed is ours to ignore; a write that fails expects no echo. */
  async _echoed(action, ids, send) {
    const echo = this._expectEcho(action, ids);
    try {
      return await send();
    } catch (err) {
      this._echoes = this._echoes.filter((e) => e !== echo);
      throw err;
    }
  }

  _takeEcho(key) {
    const i = this._echoes.findIndex((e) => e.key === key);
    if (i < 0) return false;
    this._echoes.splice(i, 1);
    return true;
  }

  _emit() {
    this.dispatchEvent(new Event("change"));
  }
}
