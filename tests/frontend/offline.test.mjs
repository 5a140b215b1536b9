import { test } from "node:test";
import assert from "node:assert/strict";
import { ApiError, errorText } from "../../frontend/js/api.js";
import { Outbox, describePart } from "../../frontend/js/offline.js";
import { outcomeText, outcomesOf, submissionText } from "../../frontend/js/submissions.js";

const offline = () => new ApiError(0, "network: down", "/api/labels", null, "PATCH");

test("the outbox sends in order, parks while offline and resumes where it stopped", async () => {
  const box = new Outbox({ scanId: 3, retryMs: [1] });
  const sent = [];
  let down = 2;
  const send = (name) => async () => {
    if (down > 0) {
      down -= 1;
      throw offline();
    }
    sent.push(name);
  };
  const a = box.push({ what: "a", send: send("a") });
  const b = box.push({ what: "b", send: send("b") });
  await box.settled([a, b]); // resolves as soon as it is parked
  assert.equal(box.offline, true);
  assert.deepEqual(box.list().map((e) => e.what), ["a", "b"]);
  await box.drained();
  assert.deepEqual(sent, ["a", "b"]);
  assert.equal(box.offline, false);
  assert.equal(box.size, 0);
});

test("a refusal rejects its own entry only; the next ones still go", async () => {
  const box = new Outbox({ scanId: 3, retryMs: [1] });
  const refused = box.push({ what: "x", send: async () => Promise.reject(new ApiError(409, "frozen", "/p")) });
  const next = box.push({ what: "y", send: async () => "fine" });
  await assert.rejects(refused.done, /frozen/);
  assert.equal(await next.done, "fine");
});

test("reloads are not listed as waiting changes", async () => {
  const box = new Outbox({ scanId: 3, retryMs: [1] });
  box.push({ what: "reload", visible: false, retry: false, send: () => new Promise(() => {}) });
  box.push({ what: "move", send: async () => null });
  assert.deepEqual(box.list().map((e) => e.what), ["move"]);
  assert.equal(box.busy, 2);
});

test("waiting changes are described in words", () => {
  assert.equal(describePart("create", [{ kind: "pick", u: 10.4, v: 20.6 }]), "place 1 pick label at (10, 21)");
  assert.equal(describePart("create", [{ status: "suggested" }, { status: "suggested" }]), "add 2 suggestions");
  assert.equal(describePart("update", [{ id: 1, status: "accepted" }, { id: 2, status: "accepted" }]), "accepted 2 labels");
  assert.equal(describePart("update", [{ id: 1, u: 3, v: 4 }]), "move 1 label");
  assert.equal(describePart("update", [{ id: 1, yaw: 1 }]), "turn 1 label");
  assert.equal(describePart("remove", [1, 2, 3]), "delete 3 labels");
});

test("errors are words, not status codes", () => {
  const at = "2026-12-15T10:42:00+00:00";
  const local = new Date(at).toLocaleTimeString([], { hour: "2-digit", minute: "2-digit" });
  const taken = new ApiError(409, "x", "/api/scans/5/reopen", { reason: "taken", taken_at: at }, "POST");
  assert.equal(errorText(taken), `the robot already took this scan at ${local}: it can no longer be reopened`);
  const again = new ApiError(409, "x", "/api/scans/5/submit", { reason: "submitted", submitted_by: "ana", submitted_at: at }, "POST");
  assert.equal(errorText(again), `this scan was already submitted by ana at ${local}`);
  const down = new ApiError(0, "network: x", "/api/scans/5/submit", null, "POST");
  assert.match(errorText(down), /^the server cannot be reached, so could not submit the scan/);
  const broken = new ApiError(500, "storage failure", "/api/scans/5/labels", null, "POST");
  assert.doesNotMatch(errorText(broken), /500/);
  const bad = new ApiError(422, [{ loc: ["body", "u"], msg: "not finite" }], "/api/labels", null, "PATCH");
  assert.equal(errorText(bad), "could not save the labels, the server did not accept it: u: not finite");
});

test("a failed job marks every accepted pick failed with its reason; done with 0 ok is failed", () => {
  const labels = [
    { id: 1, kind: "pick", status: "accepted" },
    { id: 2, kind: "pick", status: "rejected" },
    { id: 3, kind: "place", status: "accepted" },
  ];
  const failed = { job: { status: "failed", error: "arm fault", results: [] } };
  assert.deepEqual([...outcomesOf(failed, labels).entries()], [[1, { label_id: 1, success: false, error: "arm fault" }]]);
  assert.equal(outcomeText(failed.job), "robot: failed: arm fault");
  const zero = { status: "done", error: null, results: [{ label_id: 1, success: false, error: "suction lost" }] };
  assert.equal(outcomeText(zero), "robot: failed, 0/1 picks ok: suction lost");
  const fine = { status: "done", error: null, results: [{ label_id: 1, success: true }] };
  assert.equal(outcomeText(fine), "robot: done, 1/1 picks ok");
});

test("a submission reads as one line with its outcome", () => {
  const base = { scan_id: 4, submitted_at: "2026-12-15T10:42:00Z", picks: 12, succeeded: 0, failed: 12, error: "suction lost" };
  assert.match(submissionText({ ...base, outcome: "failed" }), /^scan 4 · .+ · failed 0\/12 ok: suction lost$/);
  assert.match(submissionText({ ...base, outcome: "waiting", failed: 0, error: null }), / · waiting, 12 picks$/);
  assert.match(submissionText({ ...base, outcome: "reopened" }), / · reopened$/);
});
