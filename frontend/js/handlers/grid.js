// The grid tool's controls: generate, move, rotate, resize, turn the suggestions, templates, clear,
// grid mode. Each scan gets its own GridTool (gridtool.js) and its own suggestions on arrival
// (arrival.js: fetched when the scan opens and again when `suggestions.ready` names it); this
// handler makes them and maps the keys. Accept all takes the confident suggestions first: pressed
// again (or accept_all_low), it takes the low-confidence ones too.

import { ArrivalSuggestions, POLL_MS } from "../arrival.js";
import { hitTest } from "../geometry2d.js";
import { GridTool } from "../gridtool.js";
import { prettyKey } from "../keymap.js";
import { askName } from "../ui.js";

const HOVER_PX = 12; // CSS pixels around a marker where its tooltip shows

export class GridHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    setInterval(() => this._poll(), POLL_MS);
    app.canvas.canvas.addEventListener("pointermove", (ev) => this._hover(ev));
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
    grid.addEventListener("change", () => this.state.touch("grid"));
    const arrival = new ArrivalSuggestions({ api: app.api, store: labels, scan, isCurrent: () => this.state.arrival === arrival });
    arrival.addEventListener("change", () => this.state.touch("arrival"));
    grid.arrival = arrival;
    this.state.set({ arrival });
    app.run(() => this.loadArrival(arrival));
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
      "grid.accept_all": () => this.acceptAll(false),
      "grid.accept_all_low": () => this.acceptAll(true),
    };
  }

  /**
   * A scan's suggestions were computed or posted: show them if it is open (and refresh its labels
   * first). On (re)connecting ("hello"), ask again: an event may have been missed meanwhile.
   */
  onLive(event) {
    const arrival = this.state.arrival;
    if (!arrival || arrival.status === null) return;
    const here = event.type === "suggestions.ready" && String(event.scan_id) === String(arrival.scan.id);
    if (!here && event.type !== "hello") return;
    this.app.run(async () => {
      await arrival.store.refresh(); // another tab may have placed them already
      await this.loadArrival(arrival, true);
    });
  }

  /** Fetch and place a scan's suggestions on arrival; say so when they come in while it is open. */
  async loadArrival(arrival, live = false) {
    if (this.state.arrival !== arrival) return;
    const made = await arrival.load();
    if (live && made) this.app.notify(`${made} suggestion(s) arrived: review, then accept all`, "ok");
  }

  /**
   * Accept the suggestions: the confident ones (score >= HIGH_CONFIDENCE, and every grid
   * suggestion) while any is left, else (or with `everything`) all of them.
   */
  async acceptAll(everything) {
    const arrival = this.state.arrival;
    const suggested = this.state.labelList().filter((l) => l.status === "suggested");
    const confident = suggested.filter((l) => !arrival?.isLow(l));
    const take = everything || !confident.length ? suggested : confident;
    await this.app.labelling.setStatus(take, "accepted", take.length < suggested.length ? "accept confident" : "accept all");
    const left = suggested.length - take.length;
    if (left) {
      const again = prettyKey(this.state.keymap.keyFor("grid.accept_all"));
      this.app.notify(`${left} low-confidence suggestion(s) left: check them, press ${again} again to take them too`, "info", 6000);
    }
  }

  /** While the open scan's suggestions are pending, ask again now and then (a live event may be missed). */
  _poll() {
    const arrival = this.state.arrival;
    if (arrival?.status === "pending" && !document.hidden) this.app.run(() => this.loadArrival(arrival, true));
  }

  /** Tooltip of the suggestion under the pointer: where it comes from and how confident it is. */
  _hover(ev) {
    const c = this.app.canvas;
    const r = c.canvas.getBoundingClientRect();
    const hit = hitTest(c.labels, { x: ev.clientX - r.left, y: ev.clientY - r.top }, (p) => c.view.toScreen(p), HOVER_PX);
    const tip = hit?.look?.tip ?? "";
    if (c.canvas.title !== tip) c.canvas.title = tip;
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
    this.state.touch("grid");
    return this.app.queue.event("tools");
  }
}
