// The scans a labeller passed over with Skip, for `POST /api/queue/next {"skip": [...]}`: the server
// hands one of them out only when nothing else waits. Once that happens every waiting scan has
// been passed over, so a new round begins (the list empties) and Skip cycles through all of them.

export class SkipList {
  constructor() {
    this._ids = [];
  }

  /** The labeller passed over scan `id`. */
  pass(id) {
    const key = String(id);
    if (!this._ids.includes(key)) this._ids.push(key);
  }

  has(id) {
    return this._ids.includes(String(id));
  }

  /** @returns {{skip: Array}} the body of POST /api/queue/next (ids as the server sent them) */
  body() {
    return { skip: this._ids.map((id) => (/^\d+$/.test(id) ? Number(id) : id)) };
  }

  /**
   * The queue served scan `id` (or nothing, null).
   * @returns {boolean} true when it is one the labeller passed over: nothing else waits, a new round begins
   */
  served(id) {
    if (id === null || id === undefined || !this.has(id)) return false;
    this._ids = [];
    return true;
  }

  get size() {
    return this._ids.length;
  }
}
