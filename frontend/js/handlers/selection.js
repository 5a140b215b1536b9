// Selection: which labels the next action applies to. Clicks and boxes on the canvas, Tab through
// the suggestions, Escape to clear (or to close the overlay that is open).

export class SelectionHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    this.state.addEventListener("change", (ev) => {
      if (ev.detail.keys.has("labels")) this._dropGone();
    });
  }

  actions() {
    return {
      "grid.next": () => this.cycle(1),
      "grid.prev": () => this.cycle(-1),
      "label.deselect": () => this.deselect(),
    };
  }

  /** Select `ids` (additive: toggle them in the current selection). @returns {Set} the new selection */
  select(ids, additive) {
    const next = new Set(additive ? this.state.selection : ids);
    if (additive) {
      for (const id of ids) {
        if (next.has(id)) next.delete(id);
        else next.add(id);
      }
    }
    this.state.set({ selection: next });
    return next;
  }

  clear() {
    if (this.state.selection.size) this.state.set({ selection: new Set() });
  }

  /** The selected labels (those that still exist). */
  selected() {
    const labels = this.state.labels;
    return labels ? [...this.state.selection].map((id) => labels.get(id)).filter(Boolean) : [];
  }

  /** Escape: close the help, else the ring view, else clear the selection. */
  deselect() {
    if (this.state.help) this.state.set({ help: false });
    else if (this.app.ring.open) this.app.ring.hide();
    else this.clear();
  }

  /** Select the next (direction 1) or previous (-1) suggestion, in grid order. */
  cycle(direction) {
    const sugs = this.state.labelList().filter((l) => l.status === "suggested").sort((a, b) => {
      const ai = a.grid_index ?? [0, 0];
      const bi = b.grid_index ?? [0, 0];
      return ai[0] - bi[0] || ai[1] - bi[1] || a.v - b.v || a.u - b.u;
    });
    if (!sugs.length) throw new Error("no suggestions to step through");
    const current = sugs.findIndex((l) => this.state.selection.has(l.id));
    const next = current < 0 ? (direction > 0 ? 0 : sugs.length - 1) : (current + direction + sugs.length) % sugs.length;
    this.select([sugs[next].id], false);
  }

  /** Labels that were deleted (here or elsewhere) leave the selection; a new label's temporary id becomes its own. */
  _dropGone() {
    const labels = this.state.labels;
    const ids = [...this.state.selection];
    const kept = ids.map((id) => labels?.resolve(id) ?? id).filter((id) => labels?.labels.has(id));
    if (kept.length !== ids.length || kept.some((id, i) => id !== ids[i])) this.state.set({ selection: new Set(kept) });
  }
}
