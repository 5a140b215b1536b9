// Keys and buttons: a key press or a click on a [data-action] button runs that action; "change" in
// the help remaps an action to the next key pressed (saved for the labeller on the server).

import { KeyMap, keyFromEvent, prettyKey } from "../keymap.js";

const OVERLAY_ACTIONS = new Set(["view.help", "label.deselect", "orient.ring", "orient.mode"]); // keys that work over an overlay

export class KeyHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    document.addEventListener("keydown", (ev) => this._onKey(ev));
    document.addEventListener("click", (ev) => this._onClick(ev));
    document.querySelector("#keymap-reset").addEventListener("click", () => app.run(() => this.save(new KeyMap())));
  }

  _onClick(ev) {
    const button = ev.target.closest("[data-action]");
    if (button) {
      button.blur(); // keys go to the annotator, not to the last button clicked
      this.app.dispatch(button.dataset.action);
    }
    const remap = ev.target.closest("[data-remap]");
    if (remap) this.state.set({ remapping: remap.dataset.remap });
    const recent = ev.target.closest("[data-open-scan]");
    if (recent) this.app.run(() => this.app.queue.openScanById(recent.dataset.openScan));
  }

  _onKey(ev) {
    if (ev.target.closest?.("input, textarea, select")) return;
    const key = keyFromEvent(ev);
    if (!key) return;
    const remapping = this.state.remapping;
    if (remapping) {
      ev.preventDefault();
      this.state.set({ remapping: null });
      if (key !== "Escape") this.app.run(() => this.remap(remapping, key));
      return;
    }
    const action = this.state.keymap.actionFor(key);
    if (!action) return;
    ev.preventDefault();
    const overlay = this.state.help || this.app.ring.open;
    if (overlay && !OVERLAY_ACTIONS.has(action)) return; // the scan is hidden: do not edit it blindly
    this.app.dispatch(action);
  }

  async remap(action, key) {
    const next = new KeyMap(this.state.keymap.toJSON());
    const displaced = next.remap(action, key);
    await this.save(next);
    const moved = displaced ? `; ${displaced} now on ${prettyKey(next.keyFor(displaced))}` : "";
    this.app.notify(`${action} on ${prettyKey(key)}${moved}`, "ok");
  }

  async save(keymap) {
    await this.app.api.put("/api/me/keymap", { keymap: keymap.toJSON() });
    this.state.set({ keymap });
  }
}
