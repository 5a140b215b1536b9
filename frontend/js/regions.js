// The region list beside the canvas (as Label Studio and CVAT have it): one row per label with its
// kind, state, yaw and the robot's outcome; a click selects (shift: adds), hovering points at the
// label on the canvas, the filter shows one state. Rendered incrementally: a row is rebuilt only
// when what it shows changed, so hundreds of labels and live updates stay cheap.

const STATES = ["suggested", "accepted", "rejected"];
const DEG = 180 / Math.PI;

/** What a row shows, as one string: the row is rebuilt only when this changes. */
function signature(label, n, outcome) {
  const o = outcome ? `${outcome.success}:${outcome.error ?? ""}` : "";
  return `${n}|${label.kind}|${label.status}|${Math.round(label.yaw * DEG)}|${label.source ?? ""}|${o}`;
}

/** The robot's outcome of one label in words. */
export function outcomeText(outcome) {
  if (!outcome) return "";
  if (outcome.success) return "✓ picked";
  return `✗ ${outcome.error ?? outcome.reason ?? "failed"}`;
}

export class RegionList {
  /**
   * @param {{root: HTMLElement, onSelect: (ids: Array, additive: boolean) => void,
   *   onHover: (id: *|null) => void}} o
   */
  constructor({ root, onSelect, onHover }) {
    this.root = root;
    this.list = root.querySelector("ol");
    this.count = root.querySelector(".regions-count");
    this.onSelect = onSelect;
    this.onHover = onHover;
    this.filter = "all";
    this._rows = new Map(); // label id -> {li, sig}
    this._selected = new Set();
    this._labels = [];
    root.addEventListener("click", (ev) => this._click(ev));
    this.list.addEventListener("pointerover", (ev) => this._hover(ev.target.closest("li[data-label-id]")));
    this.list.addEventListener("pointerleave", () => this.onHover(null));
    this._showFilter();
  }

  /**
   * Bring the rows in step with the labels.
   * @param {Array<{id, kind, status, yaw, source}>} labels in the store's order
   * @param {Set} selection ids of the selected labels
   * @param {Map} outcomes label id -> the robot's result {success, error?}
   */
  render(labels, selection, outcomes) {
    this._labels = labels;
    const seen = new Set();
    let previous = null;
    labels.forEach((label, i) => {
      seen.add(label.id);
      const sig = signature(label, i + 1, outcomes.get(label.id));
      let row = this._rows.get(label.id);
      if (!row) {
        row = { li: document.createElement("li"), sig: null };
        row.li.dataset.labelId = String(label.id);
        this._rows.set(label.id, row);
      }
      if (row.sig !== sig) {
        this._fill(row.li, label, i + 1, outcomes.get(label.id));
        row.sig = sig;
      }
      row.li.hidden = this.filter !== "all" && label.status !== this.filter;
      const expected = previous ? previous.nextSibling : this.list.firstChild;
      if (expected !== row.li) this.list.insertBefore(row.li, expected);
      previous = row.li;
    });
    for (const [id, row] of this._rows) {
      if (!seen.has(id)) {
        row.li.remove();
        this._rows.delete(id);
      }
    }
    this._showSelection(selection);
    this._showCounts(labels);
  }

  _fill(li, label, n, outcome) {
    li.className = `region ${label.status}`;
    li.dataset.status = label.status;
    li.dataset.kind = label.kind;
    li.dataset.outcome = outcome ? (outcome.success ? "ok" : "failed") : "";
    const cells = [
      ["n", String(n)],
      ["kind", label.kind === "place" ? "■ place" : "● pick"],
      ["state", label.status],
      ["yaw", `${Math.round(label.yaw * DEG)}°`],
      ["outcome", outcomeText(outcome)],
    ];
    li.replaceChildren(
      ...cells.map(([cls, text]) => {
        const span = document.createElement("span");
        span.className = cls;
        span.textContent = text;
        return span;
      }),
    );
    li.title = `${label.kind} label, ${label.status}${label.source ? ` (${label.source})` : ""}, yaw ${Math.round(label.yaw * DEG)}°${outcome ? `; robot: ${outcomeText(outcome)}` : ""}`;
  }

  _showSelection(selection) {
    const changed = selection !== this._selected;
    for (const id of this._selected) if (!selection.has(id)) this._rows.get(id)?.li.removeAttribute("aria-selected");
    for (const id of selection) this._rows.get(id)?.li.setAttribute("aria-selected", "true");
    this._selected = selection;
    if (changed && selection.size) {
      const first = this._rows.get([...selection][0])?.li;
      if (first && !first.hidden) first.scrollIntoView({ block: "nearest" });
    }
  }

  _showCounts(labels) {
    const n = Object.fromEntries(STATES.map((s) => [s, 0]));
    for (const l of labels) if (l.status in n) n[l.status] += 1;
    this.count.textContent = String(labels.length);
    for (const b of this.root.querySelectorAll("[data-filter]")) {
      const k = b.dataset.filter;
      b.querySelector(".n").textContent = String(k === "all" ? labels.length : n[k]);
    }
  }

  _showFilter() {
    for (const b of this.root.querySelectorAll("[data-filter]")) b.setAttribute("aria-pressed", String(b.dataset.filter === this.filter));
  }

  setFilter(filter) {
    this.filter = filter;
    this._showFilter();
    for (const l of this._labels) {
      const row = this._rows.get(l.id);
      if (row) row.li.hidden = filter !== "all" && l.status !== filter;
    }
  }

  _click(ev) {
    const f = ev.target.closest("[data-filter]");
    if (f) {
      f.blur();
      this.setFilter(f.dataset.filter);
      return;
    }
    const li = ev.target.closest("li[data-label-id]");
    if (!li) return;
    const label = this._labels.find((l) => String(l.id) === li.dataset.labelId);
    if (label) this.onSelect([label.id], ev.shiftKey || ev.ctrlKey || ev.metaKey);
  }

  _hover(li) {
    const label = li && this._labels.find((l) => String(l.id) === li.dataset.labelId);
    this.onHover(label ? label.id : null);
  }
}
