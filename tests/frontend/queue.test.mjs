import { test } from "node:test";
import assert from "node:assert/strict";
import { SkipList } from "../../frontend/js/queue.js";

test("scans passed over are sent as the skip list, numeric ids as numbers", () => {
  const s = new SkipList();
  s.pass(7);
  s.pass("8");
  s.pass(7);
  assert.deepEqual(s.body(), { skip: [7, 8] });
});

test("a scan served that was not passed over keeps the list", () => {
  const s = new SkipList();
  s.pass(1);
  assert.equal(s.served(2), false);
  assert.equal(s.served(null), false);
  assert.deepEqual(s.body(), { skip: [1] });
});

test("a passed-over scan served means all were passed over: a new round starts", () => {
  // three waiting scans, skipped in turn: 1 -> 2 -> 3 -> 1 -> 2 (the server serves the oldest skipped)
  const s = new SkipList();
  const waiting = [1, 2, 3];
  const serve = () => waiting.find((id) => !s.has(id)) ?? waiting.find((id) => s.has(id));
  const shown = [1];
  for (let i = 0; i < 4; i++) {
    s.pass(shown.at(-1));
    const next = serve();
    s.served(next);
    shown.push(next);
  }
  assert.deepEqual(shown, [1, 2, 3, 1, 2]);
});
