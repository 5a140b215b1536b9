import { test } from "node:test";
import assert from "node:assert/strict";
import { ApiError } from "../../frontend/js/api.js";
import { GridTool } from "../../frontend/js/gridtool.js";
import { LabelStore } from "../../frontend/js/labels.js";

const SCAN = 7;
const GRID = { origin: [0, 0, 0.5], axes: [[1, 0, 0], [0, 1, 0]], steps: [0.05, 0.05], counts: [2, 2] };

/** One scan on an in-memory server: its labels and its versioned grid, as the API keeps them. */
class FakeServer {
  constructor() {
    this.rows = new Map();
    this.nextId = 1;
    this.grid = { grid_state: null, grid_version: 0 };
    this.offline = new Set(); // methods whose calls fail as if the network were down
  }

  /** The calls one browser makes, logged per browser. */
  client() {
    const server = this;
    const calls = [];
    const net = (method, path) => {
      calls.push(`${method} ${path}`);
      if (server.offline.has(method)) throw new ApiError(0, "network: offline", path);
    };
    const copy = (x) => JSON.parse(JSON.stringify(x));
    return {
      calls,
      async get(path) {
        net("GET", path);
        return [...server.rows.values()].map(copy);
      },
      async post(path, body) {
        net("POST", path);
        if (path.endsWith("/grid/render") || path.endsWith("/grid/suggest")) {
          const grid = body.grid ?? GRID;
          const suggestions = [];
          for (let i = 0; i < grid.counts[0]; i++) {
            for (let j = 0; j < grid.counts[1]; j++) {
              suggestions.push({ u: 1000 * grid.origin[0] + 100 * i, v: 1000 * grid.origin[1] + 100 * j, yaw: 0, index: [i, j] });
            }
          }
          return { grid, suggestions };
        }
        if (path.endsWith("/labels/bulk")) return body.labels.map((l) => server._make(l));
        if (path.endsWith("/labels")) return server._make(body);
        if (path === "/api/labels/delete") {
          body.ids.forEach((id) => server.rows.delete(id));
          return { deleted: body.ids.length };
        }
        throw new Error(`unexpected POST ${path}`);
      },
      async patch(path, body) {
        net("PATCH", path);
        return body.labels.map((c) => copy(Object.assign(server.rows.get(c.id), c)));
      },
      async put(path, body) {
        net("PUT", path);
        assert.equal(path, `/api/scans/${SCAN}/grid`);
        if (body.version !== server.grid.grid_version) {
          throw new ApiError(409, "changed elsewhere", path, { detail: "changed elsewhere", current: copy(server.grid) });
        }
        const grid_state = body.grid === null ? null : { grid: body.grid, yaw_offset: body.yaw_offset };
        server.grid = { grid_state, grid_version: server.grid.grid_version + 1 };
        return { id: SCAN, ...copy(server.grid) };
      },
    };
  }

  _make(item) {
    const row = { status: "accepted", source: "manual", grid_index: null, ...item, id: this.nextId++ };
    this.rows.set(row.id, row);
    return { ...row };
  }

  suggested() {
    return [...this.rows.values()].filter((r) => r.status === "suggested").map((r) => [r.u, r.v]).sort();
  }
}

/** A browser opening the scan: its labels loaded, its grid tool made from the scan as the server sends it. */
async function openTab(server) {
  const api = server.client();
  const store = new LabelStore({ api, scanId: SCAN });
  await store.load();
  const scan = { id: SCAN, ...JSON.parse(JSON.stringify(server.grid)) };
  const events = [];
  const tool = new GridTool({ api, store, scan, kind: () => "pick", record: () => {} });
  tool.addEventListener("stale", () => events.push("stale"));
  return { api, store, tool, events };
}

/** Two seeds, then "generate": the first grid (GRID) with its four suggestions. */
async function firstGrid(tab) {
  const seed = (u) => ({ kind: "pick", u, v: 500, yaw: 0, status: "accepted", source: "manual" });
  await tab.store.change({ create: [seed(500), seed(600)] });
  await tab.tool.suggest();
}

test("a grid edit is written based on the version the tab holds, before the labels change", async () => {
  const server = new FakeServer();
  const a = await openTab(server);
  await firstGrid(a);
  assert.equal(server.grid.grid_version, 1);
  assert.equal(a.tool.version, 1);
  assert.deepEqual(server.suggested().length, 4);
  const put = a.api.calls.indexOf(`PUT /api/scans/${SCAN}/grid`);
  const labels = a.api.calls.lastIndexOf(`POST /api/scans/${SCAN}/labels/bulk`);
  assert.ok(put >= 0 && put < labels, a.api.calls.join(", "));
});

test("a tab that missed another's edit changes nothing and takes the newer grid and labels over", async () => {
  const server = new FakeServer();
  const a = await openTab(server);
  await firstGrid(a);
  const b = await openTab(server); // opened now: it shows A's grid
  assert.deepEqual(b.tool.grid, GRID);
  assert.equal(b.tool.version, 1);

  await a.tool.count(0, true); // A: 3 x 2, version 2
  const afterA = server.suggested();
  const callsBefore = b.api.calls.length;
  await b.tool.count(1, true); // B still holds version 1
  const sent = b.api.calls.slice(callsBefore);
  assert.ok(!sent.some((c) => /^(POST|PATCH) .*labels/.test(c)), sent.join(", ")); // only the reload
  assert.deepEqual(server.suggested(), afterA); // nothing of B's stale edit landed
  assert.equal(server.grid.grid_version, 2);
  assert.deepEqual(b.events, ["stale"]);
  assert.deepEqual(b.tool.grid.counts, [3, 2]);
  assert.equal(b.tool.version, 2);
  assert.deepEqual(b.store.list().filter((l) => l.status === "suggested").map((l) => [l.u, l.v]).sort(), afterA);

  await b.tool.count(1, true); // B carries on from A's grid
  assert.deepEqual(server.grid.grid_state.grid.counts, [3, 3]);
  assert.equal(server.suggested().length, 9);
});

test("undo of a label-only change writes no grid; undo of a grid edit writes the grid back", async () => {
  const server = new FakeServer();
  const a = await openTab(server);
  await firstGrid(a);
  const before = a.tool.state();
  await a.tool.count(0, true);
  const puts = () => a.api.calls.filter((c) => c.startsWith("PUT")).length;
  const n = puts();
  assert.equal(await a.tool.setState(a.tool.state()), true);
  assert.equal(puts(), n);
  assert.equal(await a.tool.setState(before), true);
  assert.equal(puts(), n + 1);
  assert.deepEqual(server.grid.grid_state.grid.counts, [2, 2]);
});

test("with the network gone between render and write, the edit goes on and the next write carries the grid", async () => {
  const server = new FakeServer();
  const a = await openTab(server);
  await firstGrid(a);
  server.offline = new Set(["PUT"]);
  await a.tool.count(0, true);
  assert.deepEqual(a.tool.grid.counts, [3, 2]);
  assert.equal(server.suggested().length, 6); // the labels were written
  assert.equal(server.grid.grid_version, 1); // the grid was not
  server.offline = new Set();
  await a.tool.count(1, true);
  assert.deepEqual(server.grid.grid_state.grid.counts, [3, 3]);
  assert.equal(server.grid.grid_version, 2);
});
