import { test } from "node:test";
import assert from "node:assert/strict";
import { addressWithoutToken, takeUrlToken } from "../../frontend/js/urltoken.js";

test("the token leaves the address, the rest of it stays", () => {
  assert.equal(addressWithoutToken("/apm", "?token=s3cret", ""), "/apm");
  assert.equal(addressWithoutToken("/", "?a=1&token=s3cret&b=2", "#scan=4"), "/?a=1&b=2#scan=4");
  assert.equal(addressWithoutToken("/", "", "#x"), "/#x");
});

test("a token from the address is stored and the address replaced", () => {
  const stored = new Map();
  const storage = { getItem: (k) => stored.get(k) ?? null, setItem: (k, v) => stored.set(k, v) };
  const replaced = [];
  const hist = { replaceState: (_s, _t, url) => replaced.push(url) };
  const loc = { pathname: "/apm", search: "?token=pg_abc&bucket=5", hash: "" };
  assert.equal(takeUrlToken("k", loc, hist, storage), "pg_abc");
  assert.equal(stored.get("k"), "pg_abc");
  assert.deepEqual(replaced, ["/apm?bucket=5"]);
  assert.equal(takeUrlToken("k", { pathname: "/apm", search: "", hash: "" }, hist, storage), "pg_abc");
  assert.equal(replaced.length, 1); // nothing to strip the second time
});
