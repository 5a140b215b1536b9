// Label changes on their way to the server, one Outbox per scan: sent one after another in the
// order they were made, each only to the scan it was made on. While the server cannot be reached
// the outbox is "parked": the change that failed is retried with backoff, later changes wait
// behind it (the labeller goes on working; nothing is lost), and every waiting change is listed.
// A change is safe to send twice: creates carry a client key (the server returns the label it
// already made), updates set absolute values, and deletes of labels already gone count as done.

export const RETRY_MS = [500, 1000, 2000, 4000, 8000]; // waits between attempts while offline

/** True when `err` means the server was not reached (no HTTP answer at all). */
export const isNetworkError = (err) => Boolean(err && err.status === 0);

export class Outbox extends EventTarget {
  /** @param {{scanId, retryMs?: number[]}} o Events: "change" (an entry came, went, or the link state changed). */
  constructor({ scanId, retryMs = RETRY_MS }) {
    super();
    this.scanId = scanId;
    this.retryMs = retryMs;
    this.offline = false; // the last attempt did not reach the server
    this._entries = [];
    this._running = false;
    this._wake = null; // resolves the backoff wait early (the connection is back)
    this._parkedWaiters = [];
    this._seq = 0;
  }

  /**
   * Queue one request. `send(attempt)` performs it (attempt counts earlier tries that failed).
   * @param {{what: string, send: (attempt: number) => Promise<*>, visible?: boolean, retry?: boolean}} o
   *   visible: listed as a waiting change (a reload of the labels is not); retry: retried while offline
   * @returns {{done: Promise<*>}} the entry; `done` settles with the server's answer
   */
  push({ what, send, visible = true, retry = true }) {
    const entry = { seq: ++this._seq, what, send, visible, retry, at: new Date(), attempts: 0 };
    entry.done = new Promise((resolve, reject) => {
      entry.resolve = resolve;
      entry.reject = reject;
    });
    entry.done.catch(() => {}); // the caller handles it; an unheard refusal is no page error
    this._entries.push(entry);
    this._emit();
    if (!this._running) this._run();
    return entry;
  }

  /** The changes still waiting (the first may be in flight), oldest first: [{seq, what, at, attempts}]. */
  list() {
    return this._entries.filter((e) => e.visible).map(({ seq, what, at, attempts }) => ({ seq, what, at, attempts }));
  }

  /** Waiting changes (not counting reloads). */
  get size() {
    return this._entries.filter((e) => e.visible).length;
  }

  /** Every request queued here, reloads too: for "is anything outstanding". */
  get busy() {
    return this._entries.length;
  }

  /** Resolves once `entries` were answered, or as soon as the outbox is parked offline; rejects on a refusal. */
  settled(entries) {
    if (this.offline) return Promise.resolve(); // parked: the changes are kept and follow later
    return new Promise((resolve, reject) => {
      this._parkedWaiters.push(resolve);
      Promise.all(entries.map((e) => e.done)).then(() => resolve(), reject);
    });
  }

  /** Resolves when nothing waits, or as soon as the outbox is parked offline. */
  idle() {
    if (!this._entries.length || this.offline) return Promise.resolve();
    return new Promise((resolve) => {
      this._parkedWaiters.push(resolve);
      const done = this._entries[this._entries.length - 1].done;
      done.then(resolve, resolve);
    });
  }

  /** Resolves once nothing waits any more (every change sent or refused), offline or not. */
  drained() {
    if (!this._entries.length) return Promise.resolve();
    return new Promise((resolve) => {
      const check = () => {
        if (this._entries.length) return;
        this.removeEventListener("change", check);
        resolve();
      };
      this.addEventListener("change", check);
    });
  }

  /** The connection seems back: try the waiting change now instead of after the backoff. */
  retryNow() {
    this._wake?.();
  }

  async _run() {
    this._running = true;
    while (this._entries.length) {
      const entry = this._entries[0];
      try {
        const result = await entry.send(entry.attempts);
        this._entries.shift();
        this._setOffline(false);
        entry.resolve(result);
      } catch (err) {
        entry.attempts += 1;
        if (isNetworkError(err) && entry.retry) {
          this._setOffline(true);
          await this._backoff(entry.attempts);
          continue;
        }
        this._entries.shift(); // refused, or a reload that failed: the next change goes on
        entry.reject(err);
      }
      this._emit();
    }
    this._running = false;
    this._setOffline(false); // nothing waits: the next change finds out afresh
    this._emit();
  }

  _backoff(attempts) {
    const ms = this.retryMs[Math.min(attempts - 1, this.retryMs.length - 1)];
    return new Promise((resolve) => {
      const timer = setTimeout(resolve, ms);
      this._wake = () => {
        clearTimeout(timer);
        resolve();
      };
    }).finally(() => {
      this._wake = null;
    });
  }

  _setOffline(offline) {
    if (this.offline === offline) return;
    this.offline = offline;
    if (offline) {
      const waiters = this._parkedWaiters;
      this._parkedWaiters = [];
      for (const resolve of waiters) resolve();
    }
    this._emit();
  }

  _emit() {
    this.dispatchEvent(new Event("change"));
  }
}

/** A fresh key a created label is sent with (so that sending it twice makes one label). */
export function clientKey() {
  const bytes = new Uint8Array(12);
  crypto.getRandomValues(bytes);
  return [...bytes].map((b) => b.toString(16).padStart(2, "0")).join("");
}

const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

/**
 * Words for one part of a label change, as the waiting list shows it.
 * @param {"create"|"update"|"remove"} part @param {object[]} items the created labels / updates / ids
 */
export function describePart(part, items) {
  const n = items.length;
  if (part === "remove") return `delete ${plural(n, "label")}`;
  if (part === "create") {
    if (items.every((l) => l.status === "suggested")) return `add ${plural(n, "suggestion")}`;
    const at = n === 1 ? ` at (${Math.round(items[0].u)}, ${Math.round(items[0].v)})` : "";
    return `place ${plural(n, `${items[0].kind ?? "pick"} label`)}${at}`;
  }
  const statuses = [...new Set(items.map((u) => u.status).filter(Boolean))];
  const words = [];
  if (statuses.length) words.push(`${statuses.join("/")}`);
  if (items.some((u) => u.u !== undefined || u.v !== undefined)) words.push("move");
  if (items.some((u) => u.yaw !== undefined) && !items.some((u) => u.u !== undefined)) words.push("turn");
  return `${words.join(", ") || "change"} ${plural(n, "label")}`;
}

const clock = (date) => date.toLocaleTimeString([], { hour: "2-digit", minute: "2-digit", second: "2-digit" });

/**
 * Show the waiting changes of the open scan in `root` (the banner under the header): a count,
 * what is refused meanwhile, and the whole list in a <details> that keeps its open state.
 * @param {HTMLElement} root @param {{scanId, offline: boolean, entries: Array<{what, at, attempts}>}} o
 */
export function renderOutbox(root, { scanId, offline, entries }) {
  root.hidden = !offline || entries.length === 0;
  if (root.hidden) return;
  let details = root.querySelector("details");
  if (!details) {
    root.replaceChildren();
    const text = document.createElement("span");
    text.className = "offline-text";
    details = document.createElement("details");
    details.className = "offline-list";
    details.append(document.createElement("summary"), document.createElement("ol"));
    root.append(text, details);
  }
  root.querySelector(".offline-text").textContent =
    `Connection lost: your changes are kept here and sent in order when the server is back. ` +
    "Submit, skip and opening another scan wait until then.";
  details.querySelector("summary").textContent = `${plural(entries.length, "change")} to scan ${scanId} waiting`;
  details.querySelector("ol").replaceChildren(
    ...entries.map((e) => {
      const li = document.createElement("li");
      li.textContent = `${clock(e.at)} · ${e.what}${e.attempts ? ` (tried ${e.attempts}×)` : ""}`;
      return li;
    }),
  );
}
