import { test } from "node:test";
import assert from "node:assert/strict";
import { ArrivalSuggestions, HIGH_CONFIDENCE, isLow, isOfferLabel, planOffers } from "../../frontend/js/arrival.js";
import { GridTool } from "../../frontend/js/gridtool.js";
import { LabelStore } from "../../frontend/js/labels.js";

const SCAN = 3;
const offer = (u, v, score, source = "repeat") => ({ u, v, yaw: 0.5, score, source });

/** One scan on an in-memory server: its labels, its grid, and what GET .../suggestions answers. */
class FakeServer {
  constructor(offered) {
    this.offered = offered; // {status, reason, suggestions}
    this.rows = new Map();
    this.nextId = 1;
    this.gridVersion = 0;
    this.gridSuggestions = [];
  }

  client() {
    const server = this;
    const copy = (x) => JSON.parse(JSON.stringify(x));
    return {
      async get(path) {
        if (path.endsWith("/suggestions")) return copy(server.offered);
        return [...server.rows.values()].map(copy);
      },
      async post(path, body) {
        if (path.endsWith("/grid/suggest")) return { grid: { counts: [2, 2] }, suggestions: server.gridSuggestions };
        if (path.endsWith("/labels/bulk")) return body.labels.map((l) => server._make(l));
        if (path.endsWith("/labels")) return server._make(body);
        if (path === "/api/labels/delete") {
          body.ids.forEach((id) => server.rows.delete(id));
          return { deleted: body.ids.length };
        }
        throw new Error(`unexpected POST ${path}`);
      },
      async patch(path, body) {
        return body.labels.map((c) => copy(Object.assign(server.rows.get(c.id), c)));
      },
      async put() {
        server.gridVersion += 1;
        return { grid_version: server.gridVersion };
      },
    };
  }

  _make(item) {
    const row = { status: "accepted", source: "manual", grid_index: null, ...item, id: this.nextId++ };
    this.rows.set(row.id, row);
    return { ...row };
  }

  list() {
    return [...this.rows.values()];
  }
}

async function openTab(server, scan = { id: SCAN, status: "new", product: { name: "Soap" } }) {
  const api = server.client();
  const store = new LabelStore({ api, scanId: SCAN });
  await store.load();
  const arrival = new ArrivalSuggestions({ api, store, scan });
  return { api, store, arrival };
}

test("offers are placed once per site, the better score winning, and never over a label", () => {
  const labels = [{ u: 100, v: 100, source: "manual", status: "accepted" }];
  const offers = [offer(102, 100, 0.9), offer(200, 100, 0.7), offer(300, 100, 0.8), offer(201, 101, 0.95, "model:v1")];
  const plan = planOffers(offers, labels);
  assert.deepEqual(plan.map((o) => [o.u, o.source]), [[201, "model:v1"], [300, "repeat"]]);
});

test("a source already placed on the scan is not placed again; another source's equal point tells nothing", () => {
  const offers = [offer(100, 100, 0.9), offer(200, 100, 0.9), offer(100, 100, 0.8, "model:v2"), offer(400, 100, 0.8, "model:v2")];
  const placed = [{ u: 100, v: 100, source: "grid", grid_index: null, status: "suggested" }]; // one site, shared by both
  assert.deepEqual(planOffers(offers, placed).map((o) => [o.u, o.source]), [[200, "repeat"], [400, "model:v2"]]);
  const repeatPlaced = [{ u: 200, v: 100, source: "grid", grid_index: null, status: "rejected" }];
  assert.deepEqual(planOffers(offers, repeatPlaced).map((o) => [o.u, o.source]), [[100, "model:v2"], [400, "model:v2"]]);
});

test("an offer label is a grid-sourced label without a grid cell; scores below 0.6 are low", () => {
  assert.ok(isOfferLabel({ source: "grid", grid_index: null }));
  assert.ok(!isOfferLabel({ source: "grid", grid_index: [0, 1] }));
  assert.ok(!isOfferLabel({ source: "manual", grid_index: null }));
  assert.equal(HIGH_CONFIDENCE, 0.6);
  assert.ok(isLow(0.59) && !isLow(0.6) && !isLow(null) && !isLow(undefined));
});

test("loading places the offers as suggested labels that know their source and score, once", async () => {
  const server = new FakeServer({ status: "ready", reason: null, suggestions: [offer(100, 100, 0.9), offer(200, 100, 0.4)] });
  const tab = await openTab(server);
  assert.equal(await tab.arrival.load(), 2);
  const rows = server.list();
  assert.deepEqual(rows.map((r) => [r.status, r.source, r.grid_index]), [["suggested", "grid", null], ["suggested", "grid", null]]);
  const [high, low] = tab.store.list();
  assert.deepEqual([tab.arrival.infoFor(high).score, tab.arrival.isLow(high), tab.arrival.isLow(low)], [0.9, false, true]);
  assert.equal(await tab.arrival.load(), 0); // a live event for the same suggestions: no duplicates

  const reloaded = await openTab(server); // a reload: the labels are there, matched by position
  assert.equal(await reloaded.arrival.load(), 0);
  assert.equal(reloaded.arrival.infoFor(reloaded.store.list()[1]).source, "repeat");
  assert.deepEqual(reloaded.arrival.summary(reloaded.store.list()), [{ source: "repeat", high: 1, low: 1 }]);
});

test("a scan already submitted only shows what is offered; a late answer for a scan left changes nothing", async () => {
  const server = new FakeServer({ status: "ready", reason: null, suggestions: [offer(100, 100, 0.9)] });
  const done = await openTab(server, { id: SCAN, status: "submitted" });
  assert.equal(await done.arrival.load(), 0);
  assert.equal(server.list().length, 0);
  const api = server.client();
  const store = new LabelStore({ api, scanId: SCAN });
  const left = new ArrivalSuggestions({ api, store, scan: { id: SCAN, status: "new" }, isCurrent: () => false });
  assert.equal(await left.load(), 0);
  assert.equal(left.status, null);
});

test("the notice says pending quietly, and why this tray gets nothing; a first tray only says so in the legend", async () => {
  const none = (reason) => ({ status: "none", reason, suggestions: [] });
  const first = "product 'Soap' has no accepted labels on earlier scans";
  const cases = [
    [{ status: "pending", reason: null, suggestions: [] }, "suggestions coming…", null],
    [none("the scan does not show this product"), "products look different from earlier trays of Soap: no suggestions on arrival", null],
    [none("the suggestions could not be computed (3 attempts)"), "no suggestions on arrival: the suggestions could not be computed (3 attempts)", null],
    [none(first), null, `no suggestions on arrival: ${first}`],
    [none("the scan names no product"), null, "no suggestions on arrival: the scan names no product"],
    [{ status: "ready", reason: null, suggestions: [offer(1, 1, 1)] }, null, null],
  ];
  for (const [offered, notice, quiet] of cases) {
    const tab = await openTab(new FakeServer(offered));
    await tab.arrival.load();
    assert.equal(tab.arrival.noticeText(), notice);
    assert.equal(tab.arrival.quietText(), quiet);
  }
});

test("a click replaces the suggestion on arrival at its site, and only that one", async () => {
  const server = new FakeServer({ status: "ready", reason: null, suggestions: [offer(100, 100, 0.9), offer(200, 100, 0.9)] });
  const tab = await openTab(server);
  await tab.arrival.load();
  const [first] = tab.store.list();
  assert.deepEqual(tab.arrival.replacedBy({ u: 120, v: 104 }), [first.id]);
  assert.deepEqual(tab.arrival.replacedBy({ u: 150, v: 100 }), []); // between the sites: neither
  await tab.store.change({ update: [{ id: first.id, status: "accepted" }] });
  assert.deepEqual(tab.arrival.replacedBy({ u: 100, v: 100 }), []); // accepted: the labeller's, not an offer
});

test("grid suggestions supersede suggestions on arrival at their sites and leave the others", async () => {
  const server = new FakeServer({ status: "ready", reason: null, suggestions: [offer(100, 300, 0.9), offer(900, 900, 0.9)] });
  const tab = await openTab(server);
  await tab.arrival.load();
  server.gridSuggestions = [
    { u: 100, v: 100, yaw: 0, index: [0, 0] },
    { u: 200, v: 100, yaw: 0, index: [1, 0] },
    { u: 100, v: 200, yaw: 0, index: [0, 1] },
    { u: 103, v: 298, yaw: 0, index: [0, 2] }, // the site of the first offer
  ];
  const seed = (u, v) => ({ kind: "pick", u, v, yaw: 0, status: "accepted", source: "manual" });
  await tab.store.change({ create: [seed(100, 100), seed(200, 100), seed(100, 200)] });
  const tool = new GridTool({ api: tab.api, store: tab.store, scan: { id: SCAN }, kind: () => "pick", record: () => {} });
  tool.arrival = tab.arrival;
  await tool.suggest();
  const suggested = server.list().filter((r) => r.status === "suggested");
  assert.deepEqual(suggested.map((r) => [r.u, r.v, r.grid_index]).sort(), [[103, 298, [0, 2]], [900, 900, null]]);
  await tool.suggest(); // again: the grid's own suggestions are replaced, the other offer stays
  assert.deepEqual(server.list().filter((r) => r.status === "suggested").map((r) => [r.u, r.v]).sort(), [[103, 298], [900, 900]]);
});

test("a place task gets no pick suggestions placed on it", async () => {
  const server = new FakeServer({ status: "ready", reason: null, suggestions: [offer(100, 100, 0.9)] });
  const tab = await openTab(server, { id: SCAN, status: "new", kind: "place" });
  assert.equal(await tab.arrival.load(), 0);
  assert.equal(server.list().length, 0);
});
