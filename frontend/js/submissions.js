// The labeller's recent submissions (GET /api/me/submissions) and the robot's outcome on the
// labels of a scan: a job that failed shows as failed, with the robot's reason, on every label
// it carried, never as "done" in green.

import { clockTime } from "./api.js";

/** One line for a submission: "scan 12 · 10:42 · failed 0/12 ok: suction lost". */
export function submissionText(s) {
  const head = `scan ${s.scan_id} · ${clockTime(s.submitted_at)} · `;
  if (s.outcome === "reopened") return `${head}reopened`;
  if (s.outcome === "waiting") return `${head}waiting, ${s.picks} pick${s.picks === 1 ? "" : "s"}`;
  if (s.outcome === "running") {
    return `${head}robot at work${s.taken_at ? ` since ${clockTime(s.taken_at)}` : ""}, ${s.picks} picks`;
  }
  const total = s.picks || s.succeeded + s.failed;
  const why = s.error && s.outcome !== "succeeded" ? `: ${s.error}` : "";
  return `${head}${s.outcome} ${s.succeeded}/${total} ok${why}`;
}

/** Fill the recent-submissions list `root` (<ul>); each entry opens its scan (data-open-scan). */
export function renderRecent(root, recent) {
  root.replaceChildren(
    ...recent.map((s) => {
      const li = document.createElement("li");
      const b = document.createElement("button");
      b.type = "button";
      b.dataset.openScan = String(s.scan_id);
      b.dataset.outcome = s.outcome;
      b.textContent = submissionText(s);
      b.title = s.reopenable ? "the robot has not taken it yet: it can still be reopened" : b.textContent;
      li.append(b);
      return li;
    }),
  );
  if (!recent.length) {
    const li = document.createElement("li");
    li.className = "hint";
    li.textContent = "nothing submitted yet";
    root.append(li);
  }
}

/**
 * The robot's outcome per label of `scan` ({label_id -> {success, error}}). A failed job without
 * per-pick results (the robot gave up on it) marks every accepted pick label failed with its reason.
 * @param {{job?: {status, error, results}}|null} scan @param {Array} labels the scan's labels
 */
export function outcomesOf(scan, labels) {
  const job = scan?.job;
  const outcomes = new Map((job?.results ?? []).filter((r) => r.label_id != null).map((r) => [r.label_id, r]));
  if (job?.status === "failed") {
    for (const l of labels) {
      if (l.kind === "pick" && l.status === "accepted" && !outcomes.has(l.id)) {
        outcomes.set(l.id, { label_id: l.id, success: false, error: job.error ?? "the job failed" });
      }
    }
  }
  return outcomes;
}

/** The header's robot line: "robot: failed, 0/12 picks ok: suction lost". */
export function outcomeText(job) {
  if (!job) return "";
  const results = job.results ?? [];
  const ok = results.filter((r) => r.success).length;
  const failedAll = job.status === "failed" || (results.length > 0 && ok === 0);
  const status = failedAll ? "failed" : job.status === "done" && ok < results.length ? "partly failed" : job.status;
  const reasons = [...new Set(results.filter((r) => !r.success && r.error).map((r) => r.error))];
  const why = job.error ?? reasons.join("; ");
  return `robot: ${status}${results.length ? `, ${ok}/${results.length} picks ok` : ""}${why && status !== "done" ? `: ${why}` : ""}`;
}
