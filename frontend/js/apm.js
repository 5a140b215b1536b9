// The annotations-per-minute page: fetches /api/metrics/apm and plots one line per labeller and condition.
import { takeUrlToken } from "./urltoken.js";

const TOKEN_KEY = "pickgrid.token";
const COLOURS = ["#2563eb", "#dc2626", "#16a34a", "#9333ea", "#ea580c", "#0891b2", "#be185d", "#4d7c0f"];

const signedIn = takeUrlToken(TOKEN_KEY); // at load: the address bar keeps no token

function token() {
  return localStorage.getItem(TOKEN_KEY) ?? signedIn;
}

async function load(bucket) {
  const response = await fetch(`/api/metrics/apm?bucket=${bucket}`, { headers: { Authorization: `Bearer ${token()}` } });
  if (!response.ok) throw new Error((await response.json()).detail ?? response.statusText);
  return (await response.json()).rows;
}

function seriesOf(rows, rate) {
  const series = new Map();
  for (const row of rows) {
    const name = `${row.labeller} · grid ${row.grid ? "on" : "off"} · orient ${row.orient ? "on" : "off"}`;
    if (!series.has(name)) series.set(name, []);
    if (row[rate] !== null) series.get(name).push([row.period, row[rate]]);
  }
  return series;
}

function plot(canvas, rows, rate) {
  const ratio = window.devicePixelRatio || 1;
  const { width, height } = canvas.getBoundingClientRect();
  canvas.width = width * ratio;
  canvas.height = height * ratio;
  const ctx = canvas.getContext("2d");
  ctx.scale(ratio, ratio);
  ctx.clearRect(0, 0, width, height);
  const periods = [...new Set(rows.map((r) => r.period))].sort();
  const series = seriesOf(rows, rate);
  const top = Math.max(1, ...rows.map((r) => r[rate] ?? 0)) * 1.1;
  const left = 48, right = 220, pad = 24;
  const x = (p) => left + (periods.length < 2 ? 0.5 : periods.indexOf(p) / (periods.length - 1)) * (width - left - right);
  const y = (v) => height - pad - (v / top) * (height - 2 * pad);
  ctx.strokeStyle = "#9aa3b2";
  ctx.fillStyle = "#4b5563";
  ctx.font = "12px system-ui";
  ctx.beginPath(); ctx.moveTo(left, pad); ctx.lineTo(left, height - pad); ctx.lineTo(width - right, height - pad); ctx.stroke();
  for (let i = 0; i <= 4; i++) ctx.fillText((top * i / 4).toFixed(1), 8, y(top * i / 4) + 4);
  periods.forEach((p) => ctx.fillText(p, x(p) - 30, height - 6));
  [...series.entries()].forEach(([name, points], i) => {
    ctx.strokeStyle = ctx.fillStyle = COLOURS[i % COLOURS.length];
    ctx.lineWidth = 2;
    ctx.beginPath();
    points.forEach(([p, v], k) => (k ? ctx.lineTo(x(p), y(v)) : ctx.moveTo(x(p), y(v))));
    ctx.stroke();
    points.forEach(([p, v]) => { ctx.beginPath(); ctx.arc(x(p), y(v), 3, 0, 2 * Math.PI); ctx.fill(); });
    ctx.fillText(name, width - right + 8, pad + 16 * i);
  });
}

function table(body, rows) {
  body.replaceChildren(...rows.map((r) => {
    const tr = document.createElement("tr");
    for (const value of [r.period, r.labeller, r.grid ? "on" : "off", r.orient ? "on" : "off", r.minutes, r.scans,
      r.successful_apm ?? "–", r.accurate_apm ?? "–", r.inaccurate_apm ?? "–"]) {
      const td = document.createElement("td");
      td.textContent = value;
      tr.append(td);
    }
    return tr;
  }));
}

async function refresh() {
  const status = document.querySelector("#status");
  try {
    const rows = await load(document.querySelector("#bucket").value);
    plot(document.querySelector("#plot"), rows, document.querySelector("#rate").value);
    table(document.querySelector("#table tbody"), rows);
    status.textContent = rows.length ? "" : "no scans shown yet";
    status.className = "";
  } catch (error) {
    status.textContent = `cannot load: ${error.message}`;
    status.className = "error";
  }
}

document.querySelector("#bucket").addEventListener("change", refresh);
document.querySelector("#rate").addEventListener("change", refresh);
window.addEventListener("resize", refresh);
refresh();
