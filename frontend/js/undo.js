// Undo/redo stack of entries; the entries know how to undo and redo themselves.

export class UndoStack {
  /** @param {{limit?: number}} options limit: most entries kept */
  constructor({ limit = 200 } = {}) {
    this.limit = limit;
    this._done = [];
    this._undone = [];
  }

  /** Record a new change; it clears the redo branch. */
  push(entry) {
    this._done.push(entry);
    if (this._done.length > this.limit) this._done.shift();
    this._undone.length = 0;
  }

  /** @returns {*} the entry to undo, or null; it moves to the redo branch */
  undo() {
    const entry = this._done.pop() ?? null;
    if (entry !== null) this._undone.push(entry);
    return entry;
  }

  /** @returns {*} the entry to redo, or null; it moves back to the undo branch */
  redo() {
    const entry = this._undone.pop() ?? null;
    if (entry !== null) this._done.push(entry);
    return entry;
  }

  get canUndo() {
    return this._done.length > 0;
  }

  get canRedo() {
    return this._undone.length > 0;
  }

  clear() {
    this._done.length = 0;
    this._undone.length = 0;
  }
}
