// The grid tool's controls: generate, move, rotate, resize, turn the suggestions, templates, clear,
// grid mode. Each scan gets its own GridTool (gridtool.js); this handler makes it and maps the keys.

import { GridTool } from "../gridtool.js";
import { askName } from "../ui.js";

export class GridHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    this.enabled = true; // grid mode, carried over from scan to scan
  }

  /** The grid tool of a scan whose labels `labels` holds (already loaded). */
  create(scan, labels) {
    const { app } = this;
    const grid = new GridTool({
      api: app.api,
      store: labels,
      scan,
      kind: () => this.state.kind,
      record: (name, rec, before, after) => app.undo.push({ name, rec, gridBefore: before, gridAfter: after }),
      clockwise: (u, v) => app.canvas.yawMap.clockwise(u, v),
    });
    grid.enabled = this.enabled;
    grid.addEventListener("change", () => this.state.touch("grid"));
    grid.addEventListener("stale", () => {
      app.undo.clear(); // its entries were made on a grid that is gone
      app.notify("the grid was changed in another browser: carrying on from that one", "warn", 8000);
    });
    return grid;
  }

  actions() {
    const g = () => this.state.grid;
    return {
      "grid.suggest": () => g().suggest(),
      "grid.up": () => g().move({ u: 0, v: -1 }),
      "grid.down": () => g().move({ u: 0, v: 1 }),
      "grid.left": () => g().move({ u: -1, v: 0 }),
      "grid.right": () => g().move({ u: 1, v: 0 }),
      "grid.rotate_cw": () => g().rotate(true),
      "grid.rotate_ccw": () => g().rotate(false),
      "grid.yaw_cw": () => g().turnYaw(true),
      "grid.yaw_ccw": () => g().turnYaw(false),
      "grid.grow_1": () => g().step(0, true),
      "grid.shrink_1": () => g().step(0, false),
      "grid.grow_2": () => g().step(1, true),
      "grid.shrink_2": () => g().step(1, false),
      "grid.add_col": () => g().count(0, true),
      "grid.remove_col": () => g().count(0, false),
      "grid.add_row": () => g().count(1, true),
      "grid.remove_row": () => g().count(1, false),
      "grid.save_template": () => this.saveTemplate(),
      "grid.load_template": () => this.loadTemplate(),
      "grid.clear": () => g().clear(),
      "grid.mode": () => this.toggle(),
    };
  }

  async saveTemplate() {
    const grid = this.state.grid;
    const name = await askName(document.querySelector("#name-dialog"), { title: "Save the grid as a template", value: grid.templateName() });
    if (name === null) return; // cancelled
    const t = await grid.saveTemplate(name);
    this.app.notify(`grid saved as template "${t.name ?? name}"`, "ok");
  }

  async loadTemplate() {
    const t = await this.state.grid.loadTemplate();
    this.app.notify(`template "${t.name ?? t.id}" loaded`, "ok");
  }

  /** Grid mode on/off: off, clicks only place labels and suggest nothing. */
  toggle() {
    const grid = this.state.grid;
    grid.enabled = !grid.enabled;
    this.enabled = grid.enabled;
    this.state.touch("grid");
    return this.app.queue.event("tools");
  }
}
