import { test } from "node:test";
import assert from "node:assert/strict";
import { fillPeriods, periodLabel } from "../../frontend/js/charts.js";

const p = (period, count) => ({ period, share: 1, count });

test("period labels match the server's", () => {
  const t = Date.parse("2026-12-15T10:42:17Z");
  assert.equal(periodLabel(t, "minute"), "2026-12-15T10:42Z");
  assert.equal(periodLabel(t, "hour"), "2026-12-15T10:00Z");
  assert.equal(periodLabel(t, "day"), "2026-12-15");
});

test("hours without picks are filled in, so time runs evenly", () => {
  const filled = fillPeriods([p("2026-12-15T01:00Z", 12), p("2026-12-15T04:00Z", 6)], "hour");
  assert.deepEqual(filled.map((x) => x.period), ["2026-12-15T01:00Z", "2026-12-15T02:00Z", "2026-12-15T03:00Z", "2026-12-15T04:00Z"]);
  assert.equal(filled[1].share, null);
  assert.equal(filled[1].count, 0);
  assert.equal(filled[3].count, 6);
});

test("days and minutes fill the same way; one period or a huge span is left alone", () => {
  assert.equal(fillPeriods([p("2026-12-30", 1), p("2027-01-02", 1)], "day").length, 4);
  assert.equal(fillPeriods([p("2026-12-15T10:58Z", 1), p("2026-12-15T11:01Z", 1)], "minute").length, 4);
  const one = [p("2026-12-15T10:00Z", 3)];
  assert.equal(fillPeriods(one, "hour"), one);
  const far = [p("2026-01-01T00:00Z", 1), p("2026-12-01T00:00Z", 1)];
  assert.equal(fillPeriods(far, "minute"), far);
});
