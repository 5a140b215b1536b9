// Suggestions on arrival: what GET /api/scans/{id}/suggestions offers before any click (`repeat`:
// learned from the product's earlier trays; `model:<version>`: posted by an outside model), shown
// as "suggested" labels like the grid's, so that accepting one is exactly accepting a grid
// suggestion (PATCH status accepted; the job then holds it). On the server such a label has source
// "grid" and no grid_index (the label API knows only manual and grid); which offer it came from,
// its source and score, is known here by its id or, after a reload, by its position.
// An offer is placed only at a site without a label (no duplicates at one site); a source already
// placed on this scan (a label still sits on one of its offers) is not placed again.

import { minSpacing } from "./geometry2d.js";
import { prettyKey } from "./keymap.js";

export const HIGH_CONFIDENCE = 0.6; // pickgrid.repeat.HIGH_CONFIDENCE: `a` takes these with zero clicks
export const MATCH_PX = 1; // a label this close to an offer (image pixels) is that offer, not moved
export const POLL_MS = 15_000; // while pending, ask again this often (in case a live event was missed)
const NO_PRODUCT_REASON = "the scan does not show this product";
/** Reasons that say nothing about this tray (nothing learned yet): the legend line, not the notice. */
const QUIET_REASONS = [/has no accepted labels on earlier scans$/, /^no accepted labels on earlier scans$/, /^the scan names no product$/, /^nothing to offer$/];

/** True for a label made from an offer: source "grid" without a grid cell. */
export function isOfferLabel(label) {
  return label.source === "grid" && (label.grid_index === null || label.grid_index === undefined);
}

/** True when a score is below HIGH_CONFIDENCE (a missing score: grid suggestions, confident). */
export function isLow(score) {
  return typeof score === "number" && score < HIGH_CONFIDENCE;
}

/** Site radius (image pixels) of a set of offers: a label within it sits on the offer's site. */
export function siteRadius(points) {
  return Math.max(4, 0.45 * Math.min(minSpacing(points), 200));
}

/** The offer nearest to `p` within `radius` pixels, or null. */
export function nearest(offers, p, radius) {
  let best = null;
  let bestDist = radius;
  for (const o of offers) {
    const d = Math.hypot(o.u - p.u, o.v - p.v);
    if (d <= bestDist) {
      best = o;
      bestDist = d;
    }
  }
  return best;
}

/**
 * Which offers to place as suggested labels among the scan's labels: per source, none when one of
 * its offers is already a label (placed before, e.g. before a reload; an offer at the very point
 * of another source's tells nothing); else those whose site no label and no better-scored offer
 * of another source holds.
 * @param {Array<{u, v, yaw, score, source}>} offers
 * @param {Array<{u, v, source, grid_index}>} labels
 * @returns {Array} the offers to place, best score first
 */
export function planOffers(offers, labels) {
  const bySource = groupBy(offers, (o) => o.source);
  const placedBefore = new Set();
  const radius = new Map();
  for (const [source, list] of bySource) {
    radius.set(source, siteRadius(list));
    const others = offers.filter((o) => o.source !== source);
    const own = (l) => isOfferLabel(l) && nearest(list, l, MATCH_PX) && !nearest(others, l, MATCH_PX);
    if (labels.some(own)) placedBefore.add(source);
  }
  const taken = [];
  const chosen = [];
  const candidates = offers.filter((o) => !placedBefore.has(o.source)).sort((a, b) => (b.score ?? 0) - (a.score ?? 0));
  for (const o of candidates) {
    const r = radius.get(o.source);
    if (labels.some((l) => Math.hypot(l.u - o.u, l.v - o.v) < r)) continue;
    if (taken.some((t) => Math.hypot(t.u - o.u, t.v - o.v) < r)) continue;
    taken.push(o);
    chosen.push(o);
  }
  return chosen;
}

function groupBy(items, key) {
  const groups = new Map();
  for (const item of items) {
    const k = key(item);
    if (!groups.has(k)) groups.set(k, []);
    groups.get(k).push(item);
  }
  return groups;
}

/** How a source is named to the labeller: "on arrival" for repeat, "model kp-2" for model:kp-2. */
export function sourceName(source) {
  if (source === "repeat") return "on arrival";
  if (source?.startsWith("model:")) return `model ${source.slice(6)}`;
  return source ?? "grid";
}

/** The look of an offer's marker on the canvas (drawn by canvas.js for a suggested label). */
export function offerLook(info) {
  const low = isLow(info.score);
  const colour = info.source === "repeat" ? "#a78bfa" : "#f472b6"; // violet: on arrival, pink: a model
  const score = typeof info.score === "number" ? info.score.toFixed(2) : "?";
  const tip = `${sourceName(info.source)} · score ${score}` +
    (low ? ` · low confidence (< ${HIGH_CONFIDENCE}): the first "accept all" leaves it` : "");
  return {
    style: low
      ? { stroke: colour, fill: "rgba(0,0,0,0)", dash: [3, 3] } // hollow
      : { stroke: colour, fill: colour === "#a78bfa" ? "rgba(167,139,250,0.30)" : "rgba(244,114,182,0.30)", dash: [] },
    alpha: low ? 0.75 : 1, // dimmer
    badge: low ? "?" : info.source === "repeat" ? "R" : "M",
    badgeFill: low ? "#fbbf24" : colour, // amber: look again
    colour,
    low,
    tip,
  };
}

/** Draw an offer's badge (its source letter, or "?" when low) beside its marker; `s` screen px. */
export function drawBadge(ctx, look, s) {
  const x = s.x - 14;
  const y = s.y - 13;
  ctx.save();
  ctx.globalAlpha = 1;
  ctx.setLineDash([]);
  ctx.beginPath();
  ctx.arc(x, y, 7, 0, 2 * Math.PI);
  ctx.fillStyle = look.badgeFill;
  ctx.fill();
  ctx.lineWidth = 1.5;
  ctx.strokeStyle = "#111827";
  ctx.stroke();
  ctx.font = "bold 10px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.fillStyle = "#111827";
  ctx.fillText(look.badge, x, y + 0.5);
  ctx.restore();
}

export class ArrivalSuggestions extends EventTarget {
  /**
   * @param {{api, store, scan, isCurrent: () => boolean}} o  store: the scan's LabelStore;
   *   isCurrent: false once another scan is open (a late answer then changes nothing)
   * Events: "change" (status, offers or placed labels changed).
   */
  constructor({ api, store, scan, isCurrent }) {
    super();
    this.api = api;
    this.store = store;
    this.scan = scan;
    this.isCurrent = isCurrent ?? (() => true);
    this.status = null; // null: not asked yet; then "pending" | "ready" | "none"
    this.reason = null;
    this.offers = []; // [{u, v, yaw, score, source, position?}]
    this.meta = new Map(); // label id -> offer it was placed from
    this.placed = 0; // labels placed from offers by this browser
    this.radius = new Map(); // source -> site radius of its offers (image pixels)
  }

  /**
   * Ask the server and place the offers not yet on the scan (an open pick scan; a submitted one or a
   * place task only shows the notice). @returns {Promise<number>} how many were placed now
   */
  async load() {
    const res = await this.api.get(`/api/scans/${this.scan.id}/suggestions`);
    if (!this.isCurrent()) return 0;
    this.status = res.status;
    this.reason = res.reason ?? null;
    this.offers = (res.suggestions ?? []).map((s) => ({ ...s, source: s.source ?? "repeat" }));
    this.radius = new Map([...groupBy(this.offers, (o) => o.source)].map(([k, list]) => [k, siteRadius(list)]));
    this._remember(this.store.list());
    const open = this.scan.status === "new" || this.scan.status === undefined;
    const made = open && this.scan.kind !== "place" ? await this._place() : 0; // offers are picks
    this._emit();
    return made;
  }

  async _place() {
    const plan = planOffers(this.offers, this.store.list());
    if (!plan.length) return 0;
    const create = plan.map((o) => {
      const label = { kind: "pick", u: o.u, v: o.v, yaw: o.yaw ?? 0, status: "suggested", source: "grid" };
      if (Array.isArray(o.position) && o.position.every(Number.isFinite)) label.position = o.position;
      return label;
    });
    const rec = await this.store.change({ create });
    this._remember(rec.after.filter(Boolean));
    this.placed += plan.length;
    return plan.length;
  }

  /** Note which offer each offer label came from (by its position: it was placed there). */
  _remember(labels) {
    for (const l of labels) {
      if (this.meta.has(l.id) || !isOfferLabel(l)) continue;
      const o = nearest(this.offers, l, MATCH_PX);
      if (o) this.meta.set(l.id, o);
    }
  }

  /** The offer a label came from ({source, score, ...}), or null (a manual or grid label). */
  infoFor(label) {
    if (!isOfferLabel(label)) return null;
    return this.meta.get(label.id) ?? nearest(this.offers, label, MATCH_PX);
  }

  /** True for a suggested label whose offer's score is below HIGH_CONFIDENCE. */
  isLow(label) {
    return isLow(this.infoFor(label)?.score);
  }

  /** The suggested offer label at the site of a new manual label at `p` (it replaces it: one site, one label). */
  replacedBy(p) {
    let best = null;
    let bestDist = Infinity;
    for (const l of this.store.list()) {
      const info = l.status === "suggested" ? this.infoFor(l) : null;
      if (!info) continue;
      const d = Math.hypot(l.u - p.u, l.v - p.v);
      if (d < (this.radius.get(info.source) ?? 4) && d < bestDist) {
        best = l;
        bestDist = d;
      }
    }
    return best ? [best.id] : [];
  }

  /** Labels with `look` (style, badge, tooltip) added to the suggested ones made from offers. */
  decorate(labels) {
    return labels.map((l) => {
      const info = l.status === "suggested" ? this.infoFor(l) : null;
      return info ? { ...l, look: offerLook(info) } : l;
    });
  }

  /** True when there is nothing on arrival only because nothing was learned yet (a first tray). */
  _quiet() {
    return this.status === "none" && (!this.reason || QUIET_REASONS.some((re) => re.test(this.reason)));
  }

  /** The quiet line of a first tray ("nothing learned yet"), for the legend; else null. */
  quietText() {
    return this._quiet() && this.reason ? `no suggestions on arrival: ${this.reason}` : null;
  }

  /** The one line for the notice area: pending, none with a reason about this tray, or null. */
  noticeText() {
    if (this.status === "pending") return "suggestions coming…";
    if (this.status !== "none" || this._quiet()) return null;
    const product = this.scan.product?.name;
    if (this.reason === NO_PRODUCT_REASON && product) {
      return `products look different from earlier trays of ${product}: no suggestions on arrival`;
    }
    return `no suggestions on arrival: ${this.reason}`;
  }

  /** What kind of notice noticeText() is: "pending", "different" (another product on the tray), "none", or "". */
  noticeKind() {
    if (this.status === "none" && !this._quiet()) return this.reason === NO_PRODUCT_REASON ? "different" : "none";
    return this.status === "pending" ? "pending" : "";
  }

  /** Counts of the offer labels now suggested, by source and confidence: [{source, high, low}]. */
  summary(labels) {
    const rows = new Map();
    for (const l of labels) {
      if (l.status !== "suggested") continue;
      const info = this.infoFor(l);
      if (!info) continue;
      const row = rows.get(info.source) ?? { source: info.source, high: 0, low: 0 };
      if (isLow(info.score)) row.low += 1;
      else row.high += 1;
      rows.set(info.source, row);
    }
    return [...rows.values()];
  }

  _emit() {
    this.dispatchEvent(new Event("change"));
  }
}

/**
 * The legend of the suggestions on arrival now shown, in `root`: per source how many, how many of
 * low confidence, and what the keys do with them; its title explains the marks.
 */
export function renderArrivalLegend(root, arrival, labels, keymap) {
  if (!root) return;
  const rows = arrival?.summary(labels) ?? [];
  root.replaceChildren();
  root.title = "";
  const quiet = arrival?.quietText();
  if (!rows.length && quiet) {
    const span = document.createElement("span");
    span.className = "arrival-hint";
    span.textContent = quiet;
    root.append(span);
  }
  if (!rows.length) return;
  const key = (action) => prettyKeyOf(keymap, action);
  for (const row of rows) {
    const span = document.createElement("span");
    span.className = "arrival-source";
    span.dataset.source = row.source;
    span.style.color = offerLook({ source: row.source, score: 1 }).colour;
    span.textContent = `${sourceName(row.source)}: ${row.high + row.low}` + (row.low ? ` (${row.low} low ?)` : "");
    root.append(span, " ");
  }
  const low = rows.some((r) => r.low);
  const hint = document.createElement("span");
  hint.className = "arrival-hint";
  hint.textContent = low
    ? `${key("grid.accept_all")}: confident ones · again or ${key("grid.accept_all_low")}: the ? ones too`
    : `${key("grid.accept_all")}: accept all`;
  root.append(hint);
  root.title = `Suggestions before any click. R: learned from earlier trays of this product; M: posted by a model.
Hollow, dimmer and "?": low confidence (score < ${HIGH_CONFIDENCE}), not taken by the first accept all.
Hover a mark for its source and score.`;
}

function prettyKeyOf(keymap, action) {
  return keymap ? prettyKey(keymap.keyFor(action)) : "";
}
