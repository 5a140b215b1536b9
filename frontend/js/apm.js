// The numbers page (/apm): how fast labelling goes per labeller and tools (labels per minute, time
// per scan), how the robot does over time and why its picks fail; and, for an admin, the training
// export. Data from /api/metrics/apm and /api/metrics/robot; charts are inline SVG (charts.js).

import { barChart, fillPeriods, shareColumns } from "./charts.js";
import { ExportPanel } from "./export.js";
import { TOKEN_KEY, showTokenForm } from "./signin.js";
import { NO_DATA, formatDuration, formatNumber, formatPerMinute, formatShare, ratio } from "./units.js";
import { takeUrlToken } from "./urltoken.js";

const $ = (sel) => document.querySelector(sel);
const RANGES = { all: null, day: 24 * 3600e3, week: 7 * 24 * 3600e3 }; // ms before now
const TOOLS = [ // [grid, orient] -> what the labeller had, and its colour in every chart
  { grid: true, orient: true, name: "grid + auto-orient", colour: "#2563eb" },
  { grid: true, orient: false, name: "grid", colour: "#0891b2" },
  { grid: false, orient: true, name: "auto-orient", colour: "#9333ea" },
  { grid: false, orient: false, name: "by hand", colour: "#ea580c" },
];

class HttpError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

async function get(path, token) {
  const response = await fetch(path, { headers: { Authorization: `Bearer ${token}` } });
  if (!response.ok) {
    const detail = await response.json().then((b) => b.detail, () => response.statusText);
    throw new HttpError(response.status, typeof detail === "string" ? detail : response.statusText);
  }
  return response.json();
}

const toolsOf = (row) => TOOLS.find((t) => t.grid === row.grid && t.orient === row.orient);

function sum(rows, key) {
  return rows.reduce((acc, r) => acc + (r[key] ?? 0), 0);
}

function tile(id, value, note = "") {
  $(`#t-${id}`).textContent = value;
  $(`#t-${id}-note`).textContent = note;
}

function renderTiles(rows, robot) {
  const seconds = sum(rows, "seconds");
  const labellers = new Set(rows.map((r) => r.labeller)).size;
  const labels = sum(rows, "annotations");
  const scans = sum(rows, "scans");
  const picks = sum(robot.periods, "picks");
  const ok = sum(robot.periods, "succeeded");
  tile("time", seconds > 0 ? formatDuration(seconds) : NO_DATA, labellers ? `${labellers} labeller${labellers > 1 ? "s" : ""}` : "");
  tile("labels", rows.length ? formatNumber(labels) : NO_DATA, seconds > 0 ? formatPerMinute(labels / (seconds / 60)) : "");
  tile("scans", scans ? formatNumber(scans) : NO_DATA, scans ? `${formatDuration(seconds / scans)} per scan` : "");
  tile("robot", formatShare(ok, picks), picks ? `${ok} of ${picks} picks` : "");
}

/** The chart in `card`, or its "no data" line with `why`. */
function place(card, chart, why) {
  const box = $(`#${card} .chart`);
  if (chart) return box.replaceChildren(chart);
  const p = document.createElement("p");
  p.className = "empty";
  p.textContent = `${NO_DATA}: ${why}`;
  box.replaceChildren(p);
}

function legend(card, rows) {
  const used = TOOLS.filter((t) => rows.some((r) => toolsOf(r) === t));
  $(`#${card} .legend`).replaceChildren(...used.map((t) => {
    const span = document.createElement("span");
    const swatch = document.createElement("i");
    swatch.style.background = t.colour;
    span.append(swatch, t.name);
    return span;
  }));
}

function labellerBars(rows, value, format, label, title) {
  const sorted = [...rows].sort((a, b) => a.labeller.localeCompare(b.labeller) || TOOLS.indexOf(toolsOf(a)) - TOOLS.indexOf(toolsOf(b)));
  const items = sorted.map((r) => ({ label: `${r.labeller} · ${toolsOf(r).name}`, value: value(r), colour: toolsOf(r).colour, title: title(r) }));
  return barChart(items, { format, label });
}

function renderLabellers(rows) {
  legend("c-rate", rows);
  legend("c-scan", rows);
  const why = "nobody has labelled a scan in this time";
  place("c-rate", rows.length && labellerBars(rows, (r) => ratio(r.annotations, r.minutes), formatPerMinute, "labels per minute",
    (r) => `${r.annotations} labels in ${formatDuration(r.seconds)} on screen`), why);
  place("c-scan", rows.length && labellerBars(rows, (r) => ratio(r.seconds, r.scans), formatDuration, "time per scan",
    (r) => `${r.scans} scans in ${formatDuration(r.seconds)}`), why);
}

function renderRobot(robot) {
  const reported = robot.periods.map((p) => ({
    period: p.period,
    share: ratio(p.succeeded, p.picks),
    count: p.picks,
    title: `${p.period}: ${p.succeeded} of ${p.picks} picks worked`,
  }));
  const periods = fillPeriods(reported, robot.bucket);
  place("c-robot", periods.length && shareColumns(periods, { label: "robot success over time" }), "the robot has reported no picks in this time");
  const failures = robot.failures.map((f) => ({ label: f.reason, value: f.count, colour: "#dc2626", title: `${f.count} × ${f.reason}` }));
  const picks = sum(robot.periods, "picks");
  const chart = failures.length && barChart(failures, { format: (n) => `${n} pick${n === 1 ? "" : "s"}`, label: "failures by reason", labelWidth: 230 });
  place("c-fail", chart, picks ? "every pick worked" : "the robot has reported no picks in this time");
}

function renderTable(rows) {
  $("#table tbody").replaceChildren(...rows.map((r) => {
    const tr = document.createElement("tr");
    for (const value of [r.labeller, toolsOf(r).name, formatDuration(r.seconds), r.scans, r.annotations,
      formatPerMinute(r.successful_apm), formatPerMinute(r.accurate_apm), formatPerMinute(r.inaccurate_apm)]) {
      const td = document.createElement("td");
      td.textContent = String(value);
      tr.append(td);
    }
    return tr;
  }));
}

function query() {
  const back = RANGES[$("#range").value];
  const params = new URLSearchParams();
  if (back) params.set("since", new Date(Date.now() - back).toISOString());
  return params;
}

async function refresh(token) {
  const status = $("#status");
  document.body.dataset.loaded = "";
  try {
    const params = query();
    const robotParams = new URLSearchParams(params);
    robotParams.set("bucket", $("#bucket").value);
    const [apm, robot] = await Promise.all([get(`/api/metrics/apm?${params}`, token), get(`/api/metrics/robot?${robotParams}`, token)]);
    renderTiles(apm.rows, robot);
    renderLabellers(apm.rows);
    renderRobot(robot);
    renderTable(apm.rows);
    status.textContent = "";
    status.className = "";
  } catch (error) {
    status.textContent = error.status === 403 ? "the numbers are for labellers and admins; this token is neither" : `cannot load the numbers: ${error.message}`;
    status.className = "error";
  }
  document.body.dataset.loaded = "yes";
}

async function main() {
  const token = takeUrlToken(TOKEN_KEY);
  if (!token) return showTokenForm($("#signin"));
  let me;
  try {
    me = await get("/api/me", token);
  } catch (error) {
    if (error.status !== 401) throw error;
    localStorage.removeItem(TOKEN_KEY);
    return showTokenForm($("#signin"), "that token was not accepted");
  }
  if (!["admin", "labeller"].includes(me.role)) {
    localStorage.removeItem(TOKEN_KEY);
    return showTokenForm($("#signin"), `that is a ${me.role}'s token: the numbers are for labellers and admins`);
  }
  $("#numbers").hidden = false;
  $("#user").textContent = `${me.name} (${me.role})`;
  if (me.role === "admin") {
    $("#export").hidden = false;
    new ExportPanel({ root: $("#export"), token });
  }
  for (const id of ["#range", "#bucket"]) $(id).addEventListener("change", () => refresh(token));
  await refresh(token);
}

main().catch((error) => {
  $("#numbers").hidden = false;
  $("#status").textContent = `cannot load the numbers: ${error.message}`;
  $("#status").className = "error";
});
