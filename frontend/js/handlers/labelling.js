// Labelling: placing, moving, turning, deleting labels and setting their status, every change
// recorded for undo together with the grid tool's state (so undo puts both back).

import { moveLabels, turnLabels } from "../geometry2d.js";

const TURN_RAD = (15 * Math.PI) / 180; // per press of turn-selected

export class LabellingHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
  }

  actions() {
    const { selection } = this.app;
    const suggested = () => this.state.labelList().filter((l) => l.status === "suggested");
    return {
      "grid.accept": () => this.setStatus(selection.selected(), "accepted", "accept"),
      "grid.reject": () => this.setStatus(selection.selected(), "rejected", "reject"),
      "grid.accept_all": () => this.setStatus(suggested(), "accepted", "accept all"),
      "grid.reject_all": () => this.setStatus(suggested(), "rejected", "reject all"),
      "label.delete": () => this.deleteSelected(),
      "label.delete_alt": () => this.deleteSelected(),
      "label.rotate_cw": () => this.turnSelected(true),
      "label.rotate_ccw": () => this.turnSelected(false),
      "label.kind": () => this.state.set({ kind: this.state.kind === "pick" ? "place" : "pick" }),
      "edit.undo": () => this.undo(),
      "edit.redo": () => this.redo(),
      "edit.redo_alt": () => this.redo(),
    };
  }

  /** The canvas's intents: a click or drag on the scan, a drag of selected labels or of an arrow tip. */
  canvasIntents() {
    const { app } = this;
    const labels = (ids) => ids.map((id) => this.state.labels.get(id)).filter(Boolean);
    return {
      onPlace: (p) => app.run(() => this.place(p)),
      onSelect: (ids, additive) => app.selection.select(ids, additive),
      onMove: (ids, du, dv) => app.run(() => this.change("move", { update: moveLabels(labels(ids), du, dv) })),
      onTurn: (ids, dyaw) => app.run(() => this.change("turn", { update: turnLabels(labels(ids), dyaw) })),
    };
  }

  /** A manual label (also a grid seed) where the labeller clicked; its yaw becomes the default. */
  async place({ u, v, yaw }) {
    this.app.canvas.defaultYaw = yaw;
    this.app.selection.clear();
    const label = { kind: this.state.kind, u, v, yaw, status: "accepted", source: "manual" };
    const remove = this.state.arrival?.replacedBy({ u, v }) ?? []; // one site, one label
    await this.change("place label", { create: [label], remove });
    await this.state.grid.onManualLabel();
  }

  /** Apply a label change and record it for undo (the grid tool stays as it is). */
  async change(name, change) {
    const rec = await this.state.labels.change(change, name);
    const grid = this.state.grid.state();
    this.app.undo.push({ name, rec, gridBefore: grid, gridAfter: grid });
    return rec;
  }

  setStatus(labels, status, name) {
    return labels.length ? this.change(name, { update: labels.map((l) => ({ id: l.id, status })) }) : null;
  }

  async deleteSelected() {
    const ids = [...this.state.selection];
    if (!ids.length) throw new Error("nothing selected: click a label, or shift-drag a box");
    this.app.selection.clear();
    await this.change("delete", { remove: ids });
  }

  turnSelected(clockwise) {
    const labels = this.app.selection.selected();
    if (!labels.length) throw new Error("nothing selected to turn");
    const sign = this.app.canvas.yawMap.clockwise(labels[0].u, labels[0].v) * (clockwise ? 1 : -1);
    return this.change("turn", { update: turnLabels(labels, sign * TURN_RAD) });
  }

  async undo() {
    const entry = this.app.undo.undo();
    if (!entry) throw new Error("nothing to undo");
    if (entry.undo) return entry.undo(); // an entry that is not a label change (a product's face)
    await this.state.labels.restore(entry.rec.after, entry.rec.before, `undo ${entry.name}`);
    await this.state.grid.setState(entry.gridBefore);
    this.app.notify(`undid ${entry.name}`, "info");
  }

  async redo() {
    const entry = this.app.undo.redo();
    if (!entry) throw new Error("nothing to redo");
    if (entry.redo) return entry.redo();
    await this.state.labels.restore(entry.rec.before, entry.rec.after, `redo ${entry.name}`);
    await this.state.grid.setState(entry.gridAfter);
    this.app.notify(`redid ${entry.name}`, "info");
  }
}
