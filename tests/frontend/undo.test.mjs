import { test } from "node:test";
import assert from "node:assert/strict";
import { UndoStack } from "../../frontend/js/undo.js";

test("undo returns entries newest first and redo replays them in order", () => {
  const s = new UndoStack();
  s.push("a");
  s.push("b");
  assert.equal(s.undo(), "b");
  assert.equal(s.undo(), "a");
  assert.equal(s.undo(), null);
  assert.equal(s.redo(), "a");
  assert.equal(s.redo(), "b");
  assert.equal(s.redo(), null);
});

test("a new change after undo drops the redo branch", () => {
  const s = new UndoStack();
  s.push("a");
  s.push("b");
  s.undo();
  s.push("c");
  assert.equal(s.canRedo, false);
  assert.equal(s.undo(), "c");
  assert.equal(s.undo(), "a");
});

test("the stack keeps at most limit entries, forgetting the oldest", () => {
  const s = new UndoStack({ limit: 2 });
  s.push(1);
  s.push(2);
  s.push(3);
  assert.equal(s.undo(), 3);
  assert.equal(s.undo(), 2);
  assert.equal(s.canUndo, false);
});
