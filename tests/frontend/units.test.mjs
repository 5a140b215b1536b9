import { test } from "node:test";
import assert from "node:assert/strict";
import { NO_DATA, formatBytes, formatDuration, formatNumber, formatPerMinute, formatShare, ratio } from "../../frontend/js/units.js";

test("durations read as minutes and seconds, not decimals", () => {
  assert.equal(formatDuration(517.49), "8 min 37 s");
  assert.equal(formatDuration(42), "42 s");
  assert.equal(formatDuration(3.44), "3.4 s");
  assert.equal(formatDuration(3), "3 s");
  assert.equal(formatDuration(120), "2 min");
  assert.equal(formatDuration(7500), "2 h 5 min");
  assert.equal(formatDuration(7200), "2 h");
  assert.equal(formatDuration(59.6), "1 min");
});

test("what was not measured is no data, never 0", () => {
  for (const missing of [null, undefined, NaN, Infinity, "5"]) {
    assert.equal(formatDuration(missing), NO_DATA);
    assert.equal(formatPerMinute(missing), NO_DATA);
    assert.equal(formatNumber(missing), NO_DATA);
  }
  assert.equal(formatShare(0, 0), NO_DATA);
  assert.equal(ratio(3, 0), null);
  assert.equal(formatDuration(-1), NO_DATA);
});

test("rates, shares and counts carry no trailing noise", () => {
  assert.equal(formatPerMinute(8.6249), "8.6 per min");
  assert.equal(formatPerMinute(12.49), "12 per min");
  assert.equal(formatPerMinute(0.351), "0.35 per min");
  assert.equal(formatPerMinute(0), "0 per min");
  assert.equal(formatShare(5, 6), "83 %");
  assert.equal(formatNumber(4), "4");
  assert.equal(formatNumber(2.0001), "2");
  assert.equal(ratio(3, 4), 0.75);
  assert.equal(formatBytes(340_000), "340 kB");
  assert.equal(formatBytes(2_100_000), "2.1 MB");
  assert.equal(formatBytes(12), "12 B");
});
