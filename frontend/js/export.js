// The training export for an admin: COCO keypoints or JSONL from `GET /api/export`, downloaded with
// a progress bar. The server streams one line per scan and says how many scans in `X-Export-Scans`,
// so the lines read so far measure the progress (the bytes, when it sends a Content-Length).

import { formatBytes } from "./units.js";

const EXTRA_LINES = { coco: 2, jsonl: 0 }; // COCO: a head line and a tail line around the scans

export class ExportPanel {
  /** @param {{root: HTMLElement, token: string, fetch?: typeof fetch}} o */
  constructor({ root, token, fetch: fetcher = (...a) => fetch(...a) }) {
    this.root = root;
    this.token = token;
    this.fetch = fetcher;
    this.progress = root.querySelector("progress");
    this.status = root.querySelector("[data-status]");
    this.busy = false;
    for (const button of root.querySelectorAll("button[data-format]")) {
      button.addEventListener("click", () => this.download(button.dataset.format));
    }
  }

  /** Download the export in `format` ("coco" | "jsonl") as a file, showing its progress. */
  async download(format) {
    if (this.busy) return;
    this._busy(true);
    this._show(0, `preparing the ${format.toUpperCase()} export…`);
    try {
      const response = await this.fetch(`/api/export?format=${format}`, { headers: { Authorization: `Bearer ${this.token}` } });
      if (!response.ok) throw new Error(await describe(response));
      const scans = Number(response.headers.get("X-Export-Scans"));
      const bytes = Number(response.headers.get("Content-Length")) || null;
      const body = await this._read(response, { lines: scans + EXTRA_LINES[format], bytes, scans });
      const name = filename(response.headers.get("Content-Disposition")) ?? `pickgrid-${format}.${format === "coco" ? "json" : "jsonl"}`;
      save(body, name);
      this._show(1, `saved ${name}: ${scans} scan${scans === 1 ? "" : "s"}, ${formatBytes(body.size)}`);
      this.root.dataset.done = name;
    } catch (err) {
      this._show(null, `export failed: ${err.message}`, true);
    } finally {
      this._busy(false);
    }
  }

  async _read(response, { lines, bytes, scans }) {
    const reader = response.body.getReader();
    const parts = [];
    let seen = 0, got = 0;
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      parts.push(value);
      got += value.length;
      for (const byte of value) if (byte === 10) seen += 1;
      const share = bytes ? got / bytes : lines > 0 ? Math.min(seen / lines, 1) : 0;
      this._show(share, `${Math.min(seen, scans)} of ${scans} scans · ${formatBytes(got)}`);
    }
    return new Blob(parts, { type: response.headers.get("Content-Type") ?? "application/octet-stream" });
  }

  _show(share, text, error = false) {
    this.progress.hidden = share === null;
    if (share !== null) this.progress.value = share;
    this.root.dataset.updates = String(Number(this.root.dataset.updates ?? 0) + 1);
    this.status.textContent = text;
    this.status.classList.toggle("error", error);
  }

  _busy(on) {
    this.busy = on;
    for (const button of this.root.querySelectorAll("button[data-format]")) button.disabled = on;
  }
}

/** The file name of a Content-Disposition header, or null. */
export function filename(disposition) {
  const match = /filename="?([^";]+)"?/i.exec(disposition ?? "");
  return match ? match[1] : null;
}

function save(blob, name) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

async function describe(response) {
  try {
    const detail = (await response.json()).detail;
    return typeof detail === "string" ? detail : response.statusText;
  } catch {
    return response.statusText || `HTTP ${response.status}`;
  }
}
