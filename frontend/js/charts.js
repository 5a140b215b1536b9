// Small inline-SVG charts for the numbers page: horizontal bars (one per row, value written at its
// end, "no data" where nothing was measured) and columns over time (share of successes per period,
// with the count under each). No library; each function returns an <svg> element to put in the page.

import { NO_DATA } from "./units.js";

const SVG = "http://www.w3.org/2000/svg";
const FONT = 13; // px
const ROW = 26; // px per bar
const MUTED = "#6b7280";
const GRID = "#e5e7eb";

function el(name, attrs = {}, text = undefined) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = text;
  return node;
}

function svg(width, height, label) {
  return el("svg", { viewBox: `0 0 ${width} ${height}`, width: "100%", role: "img", "aria-label": label, "font-size": FONT, "font-family": "system-ui, sans-serif" });
}

/**
 * Horizontal bars.
 * @param {{label: string, value: number|null, colour?: string, title?: string}[]} items
 * @param {{format: (v: number) => string, label: string, width?: number, labelWidth?: number}} o
 */
export function barChart(items, { format, label, width = 560, labelWidth = 210 }) {
  const height = Math.max(1, items.length) * ROW + 8;
  const root = svg(width, height, label);
  const known = items.map((i) => i.value).filter((v) => v != null && Number.isFinite(v));
  const top = Math.max(...known, 0) || 1;
  const span = width - labelWidth - 110; // room for the value text at the bar's end
  items.forEach((item, k) => {
    const y = 4 + k * ROW;
    const g = el("g", { class: "bar", "data-label": item.label });
    g.append(el("text", { x: labelWidth - 8, y: y + ROW / 2 + 4, "text-anchor": "end", fill: "#1f2937" }, clip(item.label, 36)));
    const measured = item.value != null && Number.isFinite(item.value);
    if (measured) {
      const w = Math.max(2, (item.value / top) * span);
      g.append(el("rect", { x: labelWidth, y: y + 4, width: w, height: ROW - 8, rx: 3, fill: item.colour ?? "#2563eb" }));
      g.append(el("text", { x: labelWidth + w + 6, y: y + ROW / 2 + 4, fill: "#111827", class: "value" }, format(item.value)));
    } else {
      g.append(el("text", { x: labelWidth, y: y + ROW / 2 + 4, fill: MUTED, "font-style": "italic", class: "value" }, NO_DATA));
    }
    if (item.title) g.append(el("title", {}, item.title));
    root.append(g);
  });
  return root;
}

/**
 * Columns over time: each period's share (0..1) as a column on a 0-100 % scale, its count below.
 * @param {{period: string, share: number|null, count: number, title?: string}[]} points
 * @param {{label: string, width?: number, height?: number}} o
 */
export function shareColumns(points, { label, width = 560, height = 220 }) {
  const root = svg(width, height, label);
  const left = 56, right = 8, top = 10, bottom = 42;
  const plotH = height - top - bottom;
  const y = (share) => top + (1 - share) * plotH;
  for (const pct of [0, 50, 100]) {
    root.append(el("line", { x1: left, x2: width - right, y1: y(pct / 100), y2: y(pct / 100), stroke: GRID }));
    root.append(el("text", { x: left - 6, y: y(pct / 100) + 4, "text-anchor": "end", fill: MUTED }, `${pct} %`));
  }
  const slot = (width - left - right) / Math.max(1, points.length);
  const bar = Math.min(48, slot * 0.7);
  const every = Math.ceil(points.length / 8); // at most ~8 period labels
  points.forEach((p, k) => {
    const x = left + k * slot + (slot - bar) / 2;
    const g = el("g", { class: "column", "data-period": p.period });
    if (p.share != null) {
      const h = Math.max(1, p.share * plotH);
      const fill = p.share >= 0.8 ? "#16a34a" : p.share >= 0.5 ? "#f59e0b" : "#dc2626";
      g.append(el("rect", { x, y: top + plotH - h, width: bar, height: h, rx: 2, fill }));
    }
    if (k % every === 0 || k === points.length - 1) {
      g.append(el("text", { x: x + bar / 2, y: height - bottom + 16, "text-anchor": "middle", fill: MUTED, "font-size": 11 }, shortPeriod(p.period)));
      g.append(el("text", { x: x + bar / 2, y: height - bottom + 32, "text-anchor": "middle", fill: MUTED, "font-size": 11 }, p.count ? `${p.count} picks` : "none"));
    }
    if (p.title) g.append(el("title", {}, p.title));
    root.append(g);
  });
  return root;
}

/** "2026-12-15T10:00Z" -> "11:00" (in the reader's time zone), "2026-12-15" -> "15 Dec". */
export function shortPeriod(period) {
  if (/T\d\d:\d\dZ$/.test(period)) {
    const moment = new Date(period);
    if (!Number.isNaN(moment.getTime())) return moment.toLocaleTimeString([], { hour: "2-digit", minute: "2-digit", hourCycle: "h23" });
  }
  const day = /^(\d{4})-(\d\d)-(\d\d)$/.exec(period);
  if (!day) return period;
  const month = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"][Number(day[2]) - 1];
  return `${Number(day[3])} ${month}`;
}

function clip(text, n) {
  return text.length > n ? `${text.slice(0, n - 1)}…` : text;
}

const STEP_MS = { minute: 60e3, hour: 3600e3, day: 86400e3 };
const MAX_SLOTS = 240; // periods filled in at most; a longer span is shown as it came

/** The period label the server gives the UTC moment `ms` for `bucket`. */
export function periodLabel(ms, bucket) {
  const iso = new Date(ms).toISOString(); // "2026-12-15T10:42:00.000Z"
  if (bucket === "day") return iso.slice(0, 10);
  if (bucket === "hour") return `${iso.slice(0, 13)}:00Z`;
  return `${iso.slice(0, 16)}Z`;
}

/**
 * `points` (sorted by period) with the periods between them that had nothing filled in as
 * `{period, share: null, count: 0}`, so that time runs evenly along the axis.
 */
export function fillPeriods(points, bucket) {
  const step = STEP_MS[bucket];
  if (!step || points.length < 2) return points;
  const start = Date.parse(bucket === "day" ? `${points[0].period}T00:00Z` : points[0].period);
  const end = Date.parse(bucket === "day" ? `${points.at(-1).period}T00:00Z` : points.at(-1).period);
  if (Number.isNaN(start) || Number.isNaN(end) || (end - start) / step > MAX_SLOTS) return points;
  const have = new Map(points.map((p) => [p.period, p]));
  const filled = [];
  for (let t = start; t <= end; t += step) {
    const period = periodLabel(t, bucket);
    filled.push(have.get(period) ?? { period, share: null, count: 0 });
  }
  return filled;
}
