// The annotator's state in one place: what is open, what is selected, which tools are on, what is in
// flight. Handlers change it through set() (or touch() for a field changed in place, such as the
// label store's contents); views listen to "change", whose detail.keys names the fields that changed,
// and render from it. Nothing else writes these fields.

const FIELDS = {
  me: null, // {name, role, keymap} of the signed-in labeller
  keymap: null, // KeyMap in use
  remapping: null, // action waiting for the key it is to be moved to
  scan: null, // the scan open (as the server sends it), or null
  shown: null, // id of the scan fully shown (image, labels, grid), or null
  labels: null, // LabelStore of the open scan
  grid: null, // GridTool of the open scan
  arrival: null, // ArrivalSuggestions of the open scan (suggestions before any click)
  selection: new Set(), // ids of the selected labels (replaced, never changed in place)
  kind: "pick", // kind of the labels placed next
  orient: true, // auto-orientation on
  queued: 0, // labeller actions running or waiting their turn
  recent: [], // the labeller's recent submissions, newest first (GET /api/me/submissions)
  waiting: null, // scans waiting in the queue (null: not known yet)
  live: null, // live events connected (null: connecting)
  offline: 0, // label changes waiting while the server cannot be reached (labels.outbox lists them)
  help: false, // help overlay open
  depth: false, // depth overlay shown
};

export class AppState extends EventTarget {
  /** @param {Partial<typeof FIELDS>} initial */
  constructor(initial = {}) {
    super();
    Object.assign(this, FIELDS, { selection: new Set(), recent: [] });
    this.set(initial);
  }

  /** Change some fields; listeners hear of those whose value differs. */
  set(patch) {
    const keys = [];
    for (const [key, value] of Object.entries(patch)) {
      if (!(key in FIELDS)) throw new Error(`unknown state field ${JSON.stringify(key)}`);
      if (this[key] === value) continue;
      this[key] = value;
      keys.push(key);
    }
    if (keys.length) this._emit(keys);
  }

  /** Fields whose content changed in place (the label store, the grid tool). */
  touch(...keys) {
    this._emit(keys);
  }

  /** Labeller actions and label writes not yet answered. */
  get pending() {
    return this.queued + (this.labels?.pending ?? 0);
  }

  /** The labels of the open scan (a copy of the list). */
  labelList() {
    return this.labels?.list() ?? [];
  }

  _emit(keys) {
    this.dispatchEvent(new CustomEvent("change", { detail: { keys: new Set(keys) } }));
  }
}
