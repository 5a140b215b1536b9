import { test } from "node:test";
import assert from "node:assert/strict";
import { ApiError } from "../../frontend/js/api.js";
import { LabelStore } from "../../frontend/js/labels.js";

/** An in-memory server behind the same calls LabelStore makes; `offlineFor` fails that many calls. */
class FakeApi {
  constructor() {
    this.rows = new Map();
    this.nextId = 1;
    this.calls = [];
    this.offlineFor = 0;
  }

  _net(method, path) {
    this.calls.push(`${method} ${path}`);
    if (this.offlineFor > 0) {
      this.offlineFor -= 1;
      throw new ApiError(0, "network: offline", path);
    }
  }

  _make(item) {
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
    if (path.endsWith("/labels")) return this._make(body);
    if (path.endsWith("/labels/bulk")) return body.labels.map((l) => this._make(l));
    if (path === "/api/labels/delete") {
      const missing = body.ids.filter((id) => !this.rows.has(id));
      if (missing.length) throw new ApiError(404, `labels ${missing} not found`, path);
      body.ids.forEach((id) => this.rows.delete(id));
      return { deleted: body.ids.length };
    }
    throw new Error(`unexpected POST ${path}`);
  }

  async patch(path, body) {
    this._net("PATCH", path);
    return body.labels.map((c) => {
      const row = this.rows.get(c.id);
      if (!row) throw new ApiError(404, `label ${c.id} not found`, path);
      Object.assign(row, c);
      return { ...row };
    });
  }
}

const newStore = (api, errors = []) => new LabelStore({ api, scanId: 7, onError: (e) => errors.push(e) });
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

test("a change made while offline is retried until it reaches the server", async () => {
  const api = new FakeApi();
  const waiting = [];
  const store = new LabelStore({ api, scanId: 7, onOffline: (n) => waiting.push(n) });
  api.offlineFor = 2;
  await store.change({ create: [{ kind: "pick", u: 3, v: 3, yaw: 0 }] });
  assert.deepEqual(serverView(api), [[3, 3, "accepted"]]);
  assert.ok(waiting[0] > 0, "the offline banner was told about the waiting change");
  assert.equal(waiting.at(-1), 0, "and told when it went through");
});

test("a change the server refuses is reported and the server's state is reloaded", async () => {
  const api = new FakeApi();
  const errors = [];
  const store = newStore(api, errors);
  await store.change({ create: [{ kind: "pick", u: 1, v: 1, yaw: 0 }] });
  const [label] = store.list();
  api.rows.delete(label.id); // someone else deleted it meanwhile
  await assert.rejects(store.change({ update: [{ id: label.id, u: 2 }] }), /not found/);
  assert.equal(errors.length, 1);
  assert.equal(store.list().length, 0);
});
