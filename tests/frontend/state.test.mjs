import { test } from "node:test";
import assert from "node:assert/strict";
import { AppState } from "../../frontend/js/state.js";

const heard = (state) => {
  const changes = [];
  state.addEventListener("change", (ev) => changes.push([...ev.detail.keys].sort()));
  return changes;
};

test("set tells listeners which fields changed, and only those", () => {
  const state = new AppState({ kind: "place" });
  assert.equal(state.kind, "place");
  const changes = heard(state);
  state.set({ kind: "place", help: true, queued: 2 });
  state.set({ help: true });
  assert.deepEqual(changes, [["help", "queued"]]);
  assert.equal(state.pending, 2);
});

test("touch reports a field changed in place; a misspelt field is refused", () => {
  const state = new AppState();
  const changes = heard(state);
  state.set({ labels: { pending: 3, list: () => [{ id: 1 }] } });
  state.touch("labels");
  assert.deepEqual(changes, [["labels"], ["labels"]]);
  assert.equal(state.pending, 3);
  assert.deepEqual(state.labelList(), [{ id: 1 }]);
  assert.throws(() => state.set({ selected: new Set() }), /unknown state field "selected"/);
});

test("every state starts with its own selection and recent list", () => {
  const a = new AppState();
  const b = new AppState();
  assert.notEqual(a.selection, b.selection);
  assert.notEqual(a.recent, b.recent);
  assert.equal(a.shown, null);
});
