import { test } from "node:test";
import assert from "node:assert/strict";
import { ACTIONS, DEFAULT_KEYMAP, KeyMap, keyFromEvent, prettyKey } from "../../frontend/js/keymap.js";

const ev = (key, mods = {}) => ({ key, ctrlKey: false, altKey: false, shiftKey: false, metaKey: false, ...mods });

test("default key map binds every action to a distinct key", () => {
  const keys = Object.values(DEFAULT_KEYMAP);
  assert.equal(new Set(keys).size, keys.length);
  assert.equal(keys.length, ACTIONS.length);
});

test("issue's grid controls all have an action", () => {
  const needed = [
    "grid.suggest", "grid.up", "grid.down", "grid.left", "grid.right", "grid.rotate_cw", "grid.rotate_ccw",
    "grid.yaw_cw", "grid.grow_1", "grid.shrink_1", "grid.grow_2", "grid.shrink_2", "grid.add_row",
    "grid.remove_row", "grid.add_col", "grid.remove_col", "grid.next", "grid.prev", "grid.accept",
    "grid.reject", "grid.accept_all", "grid.reject_all", "grid.save_template", "grid.load_template", "grid.clear",
  ];
  for (const id of needed) assert.ok(id in DEFAULT_KEYMAP, id);
});

test("keyFromEvent keeps shifted characters and prefixes named keys with Shift", () => {
  assert.equal(keyFromEvent(ev("?", { shiftKey: true })), "?");
  assert.equal(keyFromEvent(ev("A", { shiftKey: true })), "A");
  assert.equal(keyFromEvent(ev("Tab", { shiftKey: true })), "Shift+Tab");
  assert.equal(keyFromEvent(ev("Z", { ctrlKey: true, shiftKey: true })), "Ctrl+Z");
  assert.equal(keyFromEvent(ev("z", { metaKey: true })), "Ctrl+z");
  assert.equal(keyFromEvent(ev(" ")), "Space");
  assert.equal(keyFromEvent(ev("Shift", { shiftKey: true })), null);
});

test("actionFor finds the action of a key and null for an unbound key", () => {
  const km = new KeyMap();
  assert.equal(km.actionFor("a"), "grid.accept_all");
  assert.equal(km.actionFor("Enter"), "scan.submit");
  assert.equal(km.actionFor("F13"), null);
});

test("remap onto a taken key swaps the two actions' keys", () => {
  const km = new KeyMap();
  const displaced = km.remap("grid.accept_all", "g");
  assert.equal(displaced, "grid.suggest");
  assert.equal(km.keyFor("grid.accept_all"), "g");
  assert.equal(km.keyFor("grid.suggest"), "a");
  const keys = Object.values(km.toJSON());
  assert.equal(new Set(keys).size, keys.length);
});

test("remap onto a free key leaves other actions alone", () => {
  const km = new KeyMap();
  assert.equal(km.remap("grid.accept_all", "j"), null);
  assert.equal(km.actionFor("j"), "grid.accept_all");
  assert.equal(km.actionFor("a"), null);
  assert.equal(km.keyFor("grid.suggest"), "g");
});

test("saved overrides are applied and stale or malformed entries ignored", () => {
  const km = new KeyMap({ "grid.accept_all": "j", "no.such": "z", "grid.clear": 5 });
  assert.equal(km.keyFor("grid.accept_all"), "j");
  assert.equal(km.keyFor("grid.clear"), DEFAULT_KEYMAP["grid.clear"]);
  assert.equal(km.actionFor("z"), null);
  const round = new KeyMap(km.toJSON());
  assert.deepEqual(round.toJSON(), km.toJSON());
});

test("remap rejects unknown actions and empty keys", () => {
  const km = new KeyMap();
  assert.throws(() => km.remap("nope", "a"), /unknown action/);
  assert.throws(() => km.remap("grid.clear", ""), /expected a key/);
});

test("prettyKey shows arrows and keeps a lone plus", () => {
  assert.equal(prettyKey("Shift+ArrowUp"), "Shift+↑");
  assert.equal(prettyKey("+"), "+");
  assert.equal(prettyKey("Ctrl+z"), "Ctrl+z");
});
