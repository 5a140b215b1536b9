// HTTP client for the pickgrid API: bearer token on every call, JSON in and out, errors as ApiError.

export class ApiError extends Error {
  /**
   * @param {number} status HTTP status (0: the network failed) @param {*} detail server's detail
   * @param {string} path @param {*} [body] the whole error body (a 409 of a stale write adds `current`)
   */
  constructor(status, detail, path, body = null) {
    super(typeof detail === "string" ? detail : JSON.stringify(detail));
    this.status = status;
    this.detail = detail;
    this.path = path;
    this.body = body;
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
    try {
      response = await fetch(this.base + path, {
        method,
        headers,
        body: body === undefined ? undefined : JSON.stringify(body),
        keepalive,
      });
    } catch (err) {
      throw new ApiError(0, `network: ${err.message}`, path);
    }
    if (response.status === 204) return null;
    const text = await response.text();
    let data = null;
    try {
      data = text ? JSON.parse(text) : null;
    } catch {
      data = text;
    }
    if (!response.ok) throw new ApiError(response.status, data?.detail ?? data ?? response.statusText, path, data);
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
