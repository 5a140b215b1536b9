// Key map: every labeller action, its default key, and the pure lookup/remap logic.
// Keys are normalised strings: a printable character as typed ("a", "A", "?", "]"), a named key
// ("ArrowUp", "Enter", "Delete", "Tab", "Space"), prefixed by "Ctrl+" / "Alt+" and, for named keys
// only, "Shift+" (a shifted character already differs: "A", "?").

/** @typedef {{id: string, label: string, group: string, key: string}} Action */

/** @type {Action[]} every action the UI offers; each gets a button and a row in the help overlay */
export const ACTIONS = [
  { id: "grid.suggest", group: "Grid", label: "Generate / refresh suggestions", key: "g" },
  { id: "grid.up", group: "Grid", label: "Move grid up", key: "ArrowUp" },
  { id: "grid.down", group: "Grid", label: "Move grid down", key: "ArrowDown" },
  { id: "grid.left", group: "Grid", label: "Move grid left", key: "ArrowLeft" },
  { id: "grid.right", group: "Grid", label: "Move grid right", key: "ArrowRight" },
  { id: "grid.rotate_cw", group: "Grid", label: "Rotate grid clockwise", key: "e" },
  { id: "grid.rotate_ccw", group: "Grid", label: "Rotate grid counter-clockwise", key: "q" },
  { id: "grid.yaw_cw", group: "Grid", label: "Turn every suggestion clockwise", key: "o" },
  { id: "grid.yaw_ccw", group: "Grid", label: "Turn every suggestion counter-clockwise", key: "O" },
  { id: "grid.grow_1", group: "Grid", label: "Grow step along axis 1", key: "]" },
  { id: "grid.shrink_1", group: "Grid", label: "Shrink step along axis 1", key: "[" },
  { id: "grid.grow_2", group: "Grid", label: "Grow step along axis 2", key: "'" },
  { id: "grid.shrink_2", group: "Grid", label: "Shrink step along axis 2", key: ";" },
  { id: "grid.add_col", group: "Grid", label: "Add a column (axis 1)", key: "c" },
  { id: "grid.remove_col", group: "Grid", label: "Remove a column (axis 1)", key: "C" },
  { id: "grid.add_row", group: "Grid", label: "Add a row (axis 2)", key: "r" },
  { id: "grid.remove_row", group: "Grid", label: "Remove a row (axis 2)", key: "R" },
  { id: "grid.next", group: "Grid", label: "Select next suggestion", key: "Tab" },
  { id: "grid.prev", group: "Grid", label: "Select previous suggestion", key: "Shift+Tab" },
  { id: "grid.accept", group: "Grid", label: "Accept selected", key: "y" },
  { id: "grid.reject", group: "Grid", label: "Reject selected", key: "x" },
  { id: "grid.accept_all", group: "Grid", label: "Accept all suggestions (confident ones first; again: the rest)", key: "a" },
  { id: "grid.accept_all_low", group: "Grid", label: "Accept all suggestions, low-confidence ones too", key: "Ctrl+a" },
  { id: "grid.reject_all", group: "Grid", label: "Reject all suggestions", key: "X" },
  { id: "grid.save_template", group: "Grid", label: "Save grid as template (asks for a name)", key: "t" },
  { id: "grid.load_template", group: "Grid", label: "Load the last template (of this product) here", key: "T" },
  { id: "grid.clear", group: "Grid", label: "Clear suggestions and grid", key: "k" },
  { id: "grid.mode", group: "Grid", label: "Grid mode on/off (clicks are seeds)", key: "G" },
  { id: "label.delete", group: "Labels", label: "Delete selected", key: "Delete" },
  { id: "label.delete_alt", group: "Labels", label: "Delete selected (alternative)", key: "Backspace" },
  { id: "label.rotate_cw", group: "Labels", label: "Turn selected clockwise", key: "." },
  { id: "label.rotate_ccw", group: "Labels", label: "Turn selected counter-clockwise", key: "," },
  { id: "label.kind", group: "Labels", label: "Switch pick / place labels", key: "P" },
  { id: "label.deselect", group: "Labels", label: "Clear selection / close", key: "Escape" },
  { id: "edit.undo", group: "Labels", label: "Undo", key: "Ctrl+z" },
  { id: "edit.redo", group: "Labels", label: "Redo", key: "Ctrl+y" },
  { id: "edit.redo_alt", group: "Labels", label: "Redo (alternative)", key: "Ctrl+Z" },
  { id: "view.zoom_in", group: "View", label: "Zoom in", key: "+" },
  { id: "view.zoom_out", group: "View", label: "Zoom out", key: "-" },
  { id: "view.fit", group: "View", label: "Fit scan to window", key: "0" },
  { id: "view.depth", group: "View", label: "Depth overlay on/off", key: "d" },
  { id: "view.help", group: "View", label: "Help and key map", key: "?" },
  { id: "orient.ring", group: "Orientation", label: "Ring view: choose or change the face (asks before changing it for everyone)", key: "f" },
  { id: "orient.mode", group: "Orientation", label: "Auto-orientation on/off (on: the panel asks for a face while none is chosen)", key: "A" },
  { id: "scan.submit", group: "Scan", label: "Submit and next scan", key: "Enter" },
  { id: "scan.skip", group: "Scan", label: "Skip: another waiting scan (this one comes back last)", key: "N" },
  { id: "scan.reopen", group: "Scan", label: "Reopen the last submitted scan to correct it (until the robot takes it)", key: "B" },
];

export const DEFAULT_KEYMAP = Object.freeze(Object.fromEntries(ACTIONS.map((a) => [a.id, a.key])));

const MODIFIER_KEYS = new Set(["Shift", "Control", "Alt", "Meta", "AltGraph", "CapsLock", "OS"]);

/**
 * Normalise a keyboard event (or any {key, ctrlKey, altKey, shiftKey, metaKey}) into a key string.
 * @returns {string|null} null for a lone modifier
 */
export function keyFromEvent(ev) {
  let key = ev.key;
  if (!key || MODIFIER_KEYS.has(key)) return null;
  if (key === " ") key = "Space";
  const named = key.length > 1;
  if (!named && (ev.ctrlKey || ev.metaKey) && /^[A-Za-z]$/.test(key) && !ev.shiftKey) {
    key = key.toLowerCase();
  }
  const mods = [];
  if (ev.ctrlKey || ev.metaKey) mods.push("Ctrl");
  if (ev.altKey) mods.push("Alt");
  if (ev.shiftKey && named) mods.push("Shift");
  return [...mods, key].join("+");
}

const PRETTY = {
  ArrowUp: "↑", ArrowDown: "↓", ArrowLeft: "←", ArrowRight: "→",
  Enter: "Enter", Escape: "Esc", Delete: "Del", Backspace: "⌫", Space: "Space", Tab: "Tab",
};

/** Human-readable form of a key string ("Shift+ArrowUp" -> "Shift+↑"). */
export function prettyKey(key) {
  if (!key) return "—";
  const [, mods, base] = key.match(/^((?:(?:Ctrl|Alt|Shift)\+)*)(.+)$/);
  return mods + (PRETTY[base] ?? base);
}

/** Maps keys to actions; remapping swaps keys so that no two actions share one. */
export class KeyMap {
  /** @param {Record<string, string>|null} overrides saved map, possibly partial or stale */
  constructor(overrides = null) {
    this._map = { ...DEFAULT_KEYMAP };
    if (overrides && typeof overrides === "object") {
      for (const [action, key] of Object.entries(overrides)) {
        if (action in DEFAULT_KEYMAP && typeof key === "string" && key) this.remap(action, key);
      }
    }
  }

  /** @returns {string|null} the action bound to key */
  actionFor(key) {
    if (!key) return null;
    for (const [action, bound] of Object.entries(this._map)) if (bound === key) return action;
    return null;
  }

  keyFor(action) {
    return this._map[action] ?? null;
  }

  /**
   * Bind key to action. The action that held key (if any) takes action's old key.
   * @returns {string|null} the displaced action
   */
  remap(action, key) {
    if (!(action in this._map)) throw new Error(`unknown action ${JSON.stringify(action)}`);
    if (typeof key !== "string" || !key) throw new Error(`expected a key string, got ${JSON.stringify(key)}`);
    const previous = this._map[action];
    const holder = this.actionFor(key);
    if (holder === action) return null;
    if (holder) this._map[holder] = previous;
    this._map[action] = key;
    return holder;
  }

  /** @returns {Record<string, string>} the full map, for PUT /api/me/keymap */
  toJSON() {
    return { ...this._map };
  }
}
