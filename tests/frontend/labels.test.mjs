import { test } from "node:test";
import assert from "node:assert/strict";
import { ApiError } from "../../frontend/js/api.js";
import { LabelStore } from "../../frontend/js/labels.js";

/**
 * An in-memory server behind the same calls LabelStore makes; `offlineFor` fails that many calls
 * before they reach it, `loseAnswers` lets that many reach it and then loses their answers.
 */
class FakeApi {
  constructor() {
    this.rows = new Map();
    this.nextId = 1;
    this.calls = [];
    this.offlineFor = 0;
    this.loseAnswers = 0;
  }

  _net(method, path) {
    this.calls.push(`${method} ${path}`);
    if (this.offlineFor > 0) {
      this.offlineFor -= 1;
      throw new ApiError(0, "network: offline", path);
    }
  }

  _answer(value, path) {
    if (this.loseAnswers > 0) {
      this.loseAnswers -= 1;
      throw new ApiError(0, "network: connection reset", path);
    }
    return value;
  }

  _make(item) {
    const known = [...this.rows.values()].find((r) => item.client_key && r.client_key === item.client_key);
    if (known) return { ...known };
    const row = { status: "accepted", source: "manual", grid_index: null, ...item, id: this.nextId++ };
    this.rows.set(row.id, row);
    return { ...row };
  }

  async get(path) {
    this._net("GET", path);
    return [...this.rows.values()].map((r) => ({ ...r }));
  }

  async post(path, body) {
    this._net("POST", path);
    if (path.endsWith("/labels")) return this._answer(this._make(body), path);
    if (path.endsWith("/labels/bulk")) return this._answer(body.labels.map((l) => this._make(l)), path);
    if (path === "/api/labels/delete") {
      const missing = body.ids.filter((id) => !this.rows.has(id));
      if (missing.length) throw new ApiError(404, `labels ${missing} not found`, path);
      body.ids.forEach((id) => this.rows.delete(id));
      return this._answer({ deleted: body.ids.length }, path);
    }
    throw new Error(`unexpected POST ${path}`);
  }

  async patch(path, body) {
    this._net("PATCH", path);
    const out = body.labels.map((c) => {
      const row = this.rows.get(c.id);
      if (!row) throw new ApiError(404, `label ${c.id} not found`, path);
      Object.assign(row, c);
      return { ...row };
    });
    return this._answer(out, path);
  }
}

const newStore = (api, errors = []) => new LabelStore({ api, scanId: 7, onError: (e) => errors.push(e), retryMs: [1] });
const serverView = (api) => [...api.rows.values()].map((r) => [r.u, r.v, r.status]).sort();

test("changes reach the server in the order they were made", async () => {
  const api = new FakeApi();
  const store = newStore(api);
  store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }] });
  store.change({ create: [{ kind: "pick", u: 2, v: 2, yaw: 0 }, { kind: "pick", u: 3, v: 3, yaw: 0 }] });
  await store.idle();
  assert.deepEqual(api.calls, ["POST /api/scans/7/labels", "POST /api/scans/7/labels/bulk"]);
  assert.deepEqual([...api.rows.values()].map((r) => r.u), [1, 2, 3]);
  assert.equal(store.pending, 0);
});

test("updates and deletions show locally at once, before the server answers", async () => {
  const api = new FakeApi();
  const store = newStore(api);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }, { kind: "pick", u: 5, v: 5, yaw: 0 }] });
  const [a, b] = store.list();
  const sent = store.change({ update: [{ id: a.id, u: 9 }], remove: [b.id] });
  assert.equal(store.get(a.id).u, 9);
  assert.equal(store.get(b.id), null);
  await sent;
  assert.deepEqual(serverView(api), [[9, 1, "accepted"]]);
});

test("undoing a deletion re-creates the label and later undos follow its new id", async () => {
  const api = new FakeApi();
  const store = newStore(api);
  const made = await store.change({ create: [{ kind: "pick", u: 1, v: 2, yaw: 0.5 }] });
  const id = made.after[0].id;
  const moved = await store.change({ update: [{ id, u: 4 }] });
  const removed = await store.change({ remove: [id] });
  assert.equal(api.rows.size, 0);
  await store.restore(removed.after, removed.before); // undo delete
  assert.deepEqual(serverView(api), [[4, 2, "accepted"]]);
  assert.notEqual([...api.rows.keys()][0], id);
  await store.restore(moved.after, moved.before); // undo move: addresses the re-created label
  assert.deepEqual(serverView(api), [[1, 2, "accepted"]]);
  await store.restore(made.after, made.before); // undo create
  assert.equal(api.rows.size, 0);
});

test("a change made while offline is kept, listed, and retried until it reaches the server", async () => {
  const api = new FakeApi();
  const waiting = [];
  const store = new LabelStore({ api, scanId: 7, onOffline: (n) => waiting.push(n), retryMs: [1] });
  api.offlineFor = 2;
  const rec = await store.change({ create: [{ kind: "pick", u: 3, v: 3, yaw: 0 }] }, "place label");
  assert.equal(store.list().length, 1, "shown at once, under a temporary id");
  assert.deepEqual(store.outbox.list().map((e) => e.what), ["place label: place 1 pick label at (3, 3)"]);
  await store.outbox.drained();
  assert.deepEqual(serverView(api), [[3, 3, "accepted"]]);
  assert.equal(store.list()[0].id, [...api.rows.keys()][0], "the server's id replaced the temporary one");
  assert.equal(rec.after[0].id, store.list()[0].id, "and the undo record follows it");
  assert.ok(waiting.some((n) => n > 0), "the offline banner was told about the waiting change");
  assert.equal(waiting.at(-1), 0, "and told when it went through");
});

test("offline, every change waits in order and lands on its labels once, answers lost or not", async () => {
  const api = new FakeApi();
  const store = newStore(api);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }] });
  const [first] = store.list();
  api.offlineFor = 3;
  await store.change({ create: [{ kind: "pick", u: 5, v: 5, yaw: 0 }] }, "place label");
  const made = store.list().find((l) => l.u === 5);
  await store.change({ update: [{ id: made.id, u: 6 }] }, "move");
  await store.change({ update: [{ id: first.id, status: "rejected" }] }, "reject");
  await store.change({ remove: [first.id] }, "delete");
  assert.equal(store.waiting, 4);
  assert.deepEqual(
    store.outbox.list().map((e) => e.what),
    ["place label: place 1 pick label at (5, 5)", "move: move 1 label", "reject: rejected 1 label", "delete: delete 1 label"],
  );
  api.loseAnswers = 2; // the create and the move reach the server, their answers do not come back
  await store.outbox.drained();
  assert.deepEqual(serverView(api), [[6, 5, "accepted"]]);
  assert.equal(api.rows.size, 1, "the create sent again made no second label");
  assert.equal(store.waiting, 0);
  assert.deepEqual(store.list().map((l) => [l.u, l.v]), [[6, 5]]);
});

test("a delete whose first try landed counts as done when sent again", async () => {
  const api = new FakeApi();
  const store = newStore(api);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }, { kind: "pick", u: 2, v: 2, yaw: 0 }] });
  const ids = store.list().map((l) => l.id);
  api.loseAnswers = 1;
  const errors = [];
  await store.change({ remove: ids }).catch((e) => errors.push(e));
  await store.outbox.drained();
  assert.equal(api.rows.size, 0);
  assert.deepEqual(errors, []);
});

test("a change the server refuses is reported once and the server's state is reloaded", async () => {
  const api = new FakeApi();
  const errors = [];
  const store = newStore(api, errors);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }] });
  const [label] = store.list();
  api.rows.delete(label.id); // someone else deleted it meanwhile
  await assert.rejects(store.change({ update: [{ id: label.id, u: 2 }] }), /not found/);
  await store.outbox.drained();
  assert.equal(errors.length, 0, "the action heard the refusal: no second report");
  assert.equal(store.list().length, 0);
});

test("a refusal of a change made offline is reported by the store (its action is long done)", async () => {
  const api = new FakeApi();
  const errors = [];
  const store = newStore(api, errors);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }] });
  const [label] = store.list();
  api.rows.delete(label.id);
  api.offlineFor = 1;
  await store.change({ update: [{ id: label.id, u: 2 }] }); // parked: resolves
  await store.outbox.drained();
  assert.equal(errors.length, 1);
  assert.equal(store.list().length, 0);
});

test("the echo of an own write reloads nothing; anyone else's change reloads", async () => {
  const api = new FakeApi();
  const store = newStore(api);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }] });
  const [label] = store.list();
  const gets = () => api.calls.filter((c) => c.startsWith("GET")).length;
  await store.remoteChange({ action: "created", label_ids: [label.id] });
  assert.equal(gets(), 0);
  api.rows.get(label.id).u = 9; // another tab moved it
  await store.remoteChange({ action: "updated", label_ids: [label.id] });
  assert.equal(gets(), 1);
  assert.equal(store.get(label.id).u, 9);
});
