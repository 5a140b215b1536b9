// Keys and buttons: a key press or a click on a [data-action] button runs that action; "change" in
// the help remaps an action to the next key pressed (saved for the labeller on the server).

import { KeyMap, keyFromEvent, prettyKey } from "../keymap.js";
import { actionName } from "../ui.js";

const OVERLAY_ACTIONS = new Set(["view.help", "label.deselect", "orient.ring", "orient.mode"]); // keys that work over an overlay

export class KeyHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    document.addEventListener("keydown", (ev) => this._onKey(ev));
    document.addEventListener("click", (ev) => this._onClick(ev));
    document.querySelector("#keymap-reset").addEventListener("click", () => app.run(() => this.reset()));
    const search = document.querySelector("#help-search");
    search.addEventListener("input", () => this.state.touch("remapping")); // the help re-renders, filtered
    search.addEventListener("keydown", (ev) => {
      if (ev.key !== "Escape") return;
      if (search.value) search.value = "";
      else this.state.set({ help: false });
      search.blur();
      this.state.touch("remapping");
    });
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
    this.app.notify(remapMessage(action, key, displaced, displaced && next.keyFor(displaced)), "ok", 6000);
  }

  async reset() {
    const changed = Object.entries(new KeyMap().toJSON()).filter(([a, k]) => this.state.keymap.keyFor(a) !== k).length;
    await this.save(new KeyMap());
    this.app.notify(changed ? `key map reset to the defaults (${changed} key${changed === 1 ? "" : "s"} changed back)` : "key map reset: it already was the defaults", "ok");
  }

  async save(keymap) {
    await this.app.api.put("/api/me/keymap", { keymap: keymap.toJSON() });
    this.state.set({ keymap });
  }
}

/** A remap in words: "Accept all is now g; Generate / refresh suggestions moved to a". */
export function remapMessage(action, key, displaced, displacedKey) {
  const moved = displaced ? `; ${actionName(displaced)} moved to ${prettyKey(displacedKey)}` : "";
  return `${actionName(action)} is now ${prettyKey(key)}${moved}`;
}
