// HTTP client for the pickgrid API: bearer token on every call, JSON in and out, errors as ApiError.

export class ApiError extends Error {
  /**
   * @param {number} status HTTP status (0: the network failed) @param {*} detail server's detail
   * @param {string} path @param {*} [body] the whole error body (a 409 of a stale write adds `current`)
   * @param {string} [method] the request's method
   */
  constructor(status, detail, path, body = null, method = "GET") {
    super(typeof detail === "string" ? detail : JSON.stringify(detail));
    this.status = status;
    this.detail = detail;
    this.path = path;
    this.body = body;
    this.method = method;
  }

  get offline() {
    return this.status === 0;
  }
}

/** Human-readable text of a FastAPI error detail (a string or a list of validation errors). */
export function describeDetail(detail) {
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => (d && d.msg ? `${(d.loc ?? []).slice(1).join(".")}: ${d.msg}` : JSON.stringify(d))).join("; ");
  }
  return JSON.stringify(detail);
}

export const REQUEST_TIMEOUT_MS = 20_000; // a request unanswered this long counts as the network failing

/** Local wall-clock time "10:42" of an ISO time from the server. */
export function clockTime(iso) {
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? String(iso) : date.toLocaleTimeString([], { hour: "2-digit", minute: "2-digit" });
}

/** What a request was for, in words ("submit the scan"), from its method and path. */
function purpose(method, path) {
  const p = path.split("?")[0];
  if (/\/submit$/.test(p)) return "submit the scan";
  if (/\/reopen$/.test(p)) return "reopen the scan";
  if (/\/queue\/next$/.test(p) || /\/lease$/.test(p)) return "open a scan";
  if (/\/release$/.test(p)) return "give the scan back";
  if (/\/grid\//.test(p)) return "compute the grid";
  if (/label/.test(p)) return method === "GET" ? "load the labels" : "save the labels";
  return method === "GET" ? "load" : "save";
}

/**
 * An error in words for the labeller, never a bare HTTP code: the server's message (it says
 * what was wrong), and for the common conflicts who and when, in local time.
 */
export function errorText(err) {
  if (!(err instanceof ApiError)) return err?.message ?? String(err);
  const body = err.body && typeof err.body === "object" ? err.body : {};
  const detail = describeDetail(err.detail);
  const what = purpose(err.method, err.path ?? "");
  if (err.offline) return `the server cannot be reached, so could not ${what}: check the connection and try again`;
  if (err.status === 409 && body.reason === "submitted") {
    return `this scan was already submitted by ${body.submitted_by} at ${clockTime(body.submitted_at)}`;
  }
  if (err.status === 409 && body.reason === "taken") {
    return `the robot already took this scan at ${clockTime(body.taken_at)}: it can no longer be reopened`;
  }
  if (err.status === 401) return "your sign-in is no longer accepted: reload the page and sign in again";
  if (err.status === 403) return `not allowed: ${detail}`;
  if (err.status === 413) return `too large to ${what}: ${detail}`;
  if (err.status === 422) return `could not ${what}, the server did not accept it: ${detail}`;
  if (err.status >= 500) return `the server failed to ${what} (it logged why); try again, and tell an admin if it keeps failing`;
  return `could not ${what}: ${detail}`;
}

export class Api {
  constructor({ token, base = "" }) {
    this.token = token;
    this.base = base;
  }

  /** @returns {Promise<*>} parsed JSON, or null for 204 */
  async request(method, path, body = undefined, { keepalive = false } = {}) {
    const headers = { Authorization: `Bearer ${this.token}` };
    if (body !== undefined) headers["Content-Type"] = "application/json";
    let response;
    const abort = new AbortController();
    const timer = setTimeout(() => abort.abort(), REQUEST_TIMEOUT_MS);
    try {
      response = await fetch(this.base + path, {
        method,
        headers,
        body: body === undefined ? undefined : JSON.stringify(body),
        keepalive,
        signal: abort.signal,
      });
    } catch (err) {
      const why = abort.signal.aborted ? `no answer within ${REQUEST_TIMEOUT_MS / 1000} s` : err.message;
      throw new ApiError(0, `network: ${why}`, path, null, method);
    } finally {
      clearTimeout(timer);
    }
    if (response.status === 204) return null;
    const text = await response.text();
    let data = null;
    try {
      data = text ? JSON.parse(text) : null;
    } catch {
      data = text;
    }
    if (!response.ok) throw new ApiError(response.status, data?.detail ?? data ?? response.statusText, path, data, method);
    return data;
  }

  get(path) {
    return this.request("GET", path);
  }

  post(path, body = {}, options = {}) {
    return this.request("POST", path, body, options);
  }

  patch(path, body) {
    return this.request("PATCH", path, body);
  }

  put(path, body) {
    return this.request("PUT", path, body);
  }

  del(path) {
    return this.request("DELETE", path);
  }

  /** Fetch an image with the token; @returns {Promise<HTMLImageElement>} decoded, from a blob URL */
  async image(path) {
    let response;
    try {
      response = await fetch(this.base + path, { headers: { Authorization: `Bearer ${this.token}` } });
    } catch (err) {
      throw new ApiError(0, `network: ${err.message}`, path);
    }
    if (!response.ok) {
      let detail = response.statusText;
      try {
        detail = (await response.json()).detail ?? detail;
      } catch {
        /* not JSON */
      }
      throw new ApiError(response.status, detail, path);
    }
    const url = URL.createObjectURL(await response.blob());
    const img = new Image();
    img.src = url;
    await img.decode();
    return img;
  }

  /** The WebSocket URL of the live event stream. */
  wsUrl() {
    const loc = window.location;
    const proto = loc.protocol === "https:" ? "wss:" : "ws:";
    return `${proto}//${loc.host}${this.base}/api/ws?token=${encodeURIComponent(this.token)}`;
  }
}
