// The annotator, put together: one AppState, the views that render it, and one handler per
// interaction (labelling, selection, grid tool, queue and lease, orientation, view, keys). Every
// labeller action is an entry of ACTIONS (keymap.js), reachable by its key (remappable) and its
// button; actions run one after another, and an action's error becomes a toast.

import { Api, errorText } from "./api.js";
import { AnnotatorCanvas } from "./canvas.js";
import { GridHandler } from "./handlers/grid.js";
import { KeyHandler } from "./handlers/keys.js";
import { LabellingHandler } from "./handlers/labelling.js";
import { ORIENT_KEY, OrientationHandler } from "./handlers/orientation.js";
import { QueueHandler } from "./handlers/queue.js";
import { SelectionHandler } from "./handlers/selection.js";
import { ViewHandler } from "./handlers/view.js";
import { KeyMap } from "./keymap.js";
import { RegionList } from "./regions.js";
import { FaceIndicator, RingPanel } from "./ring.js";
import { forgetToken, showSignIn, takeToken } from "./session.js";
import { AppState } from "./state.js";
import { installTestHook } from "./testhook.js";
import { Toasts } from "./ui.js";
import { UndoStack } from "./undo.js";
import { Views } from "./views.js";
import { LiveEvents } from "./ws.js";

const $ = (sel) => document.querySelector(sel);

class App {
  constructor() {
    this.state = new AppState({ orient: localStorage.getItem(ORIENT_KEY) !== "off" });
    this.toasts = new Toasts($("#toasts"));
    this.undo = new UndoStack();
    this.actions = {};
    this._queue = Promise.resolve(); // the labeller's actions, one after another
  }

  async start() {
    const token = takeToken();
    if (!token) return showSignIn();
    this.api = new Api({ token });
    let me;
    try {
      me = await this.api.get("/api/me");
    } catch (err) {
      if (err.status === 401) {
        forgetToken();
        return showSignIn("that token was not accepted");
      }
      me = { name: "?", role: "?", keymap: null };
      this.notifyError(err);
    }
    this.state.set({ me, keymap: new KeyMap(me.keymap) });
    this._build();
    this._connectLive();
    const wanted = new URLSearchParams(location.hash.slice(1)).get("scan");
    if (!wanted || !(await this.queue.reopenScan(wanted))) await this.queue.nextScan();
  }

  _build() {
    $("#app").hidden = false;
    this.selection = new SelectionHandler(this);
    this.labelling = new LabellingHandler(this);
    this.canvas = new AnnotatorCanvas($("#view"), this.labelling.canvasIntents());
    this.ring = new RingPanel({ root: $("#ring"), api: this.api, notify: (m, k) => this.notify(m, k) });
    const regions = new RegionList({
      root: $("#regions"),
      onSelect: (ids, additive) => this.selection.select(ids, additive),
      onHover: (id) => {
        this.canvas.highlight = id;
        this.canvas.requestRedraw();
      },
    });
    const face = new FaceIndicator({ root: $("#face"), ring: this.ring });
    this.views = new Views({ state: this.state, canvas: this.canvas, face, regions });
    this.gridTool = new GridHandler(this);
    this.queue = new QueueHandler(this);
    this.orientation = new OrientationHandler(this);
    this.keys = new KeyHandler(this);
    const handlers = [this.selection, this.labelling, this.gridTool, this.queue, this.orientation, new ViewHandler(this)];
    this.actions = Object.assign({}, ...handlers.map((h) => h.actions()));
    this._live = handlers.filter((h) => h.onLive);
    installTestHook(this);
  }

  _connectLive() {
    this.live = new LiveEvents(this.api.wsUrl());
    this.live.addEventListener("status", (ev) => {
      this.state.set({ live: ev.detail });
      if (ev.detail && this.state.labels) this.state.labels.refresh().catch(() => {});
    });
    this.live.addEventListener("event", (ev) => {
      for (const handler of this._live) handler.onLive(ev.detail);
    });
  }

  /**
   * Run one labeller action after the previous ones, reporting its error. An action runs only on
   * the scan it was made on: when another scan is open by its turn (the one before submitted or
   * skipped), it is dropped, never applied to the new scan (`silent`: without saying so).
   */
  run(fn, { silent = false } = {}) {
    this.queue.worked = true;
    this.state.set({ queued: this.state.queued + 1 });
    const madeOn = String(this.state.scan?.id ?? "");
    const job = this._queue.then(() => {
      if (String(this.state.scan?.id ?? "") === madeOn) return fn();
      if (!silent) this._dropped(madeOn);
      return undefined;
    });
    this._queue = job
      .catch((err) => this.notifyError(err))
      .finally(() => this.state.set({ queued: this.state.queued - 1 }));
    return job.catch(() => {});
  }

  /** Run the action with this id (from its key or its button). */
  dispatch(action) {
    const handler = this.actions[action];
    if (!handler) return;
    this.run(async () => {
      if (!this.state.scan && !action.startsWith("view.") && action !== "scan.skip") throw new Error("no scan open");
      await handler();
    });
  }

  notify(message, kind = "info", ms = undefined) {
    this.toasts.show(message, kind, ms);
  }

  notifyError(err) {
    this.notify(errorText(err), "error");
  }

  /** Say (once per burst) that key presses made on scan `scanId` were dropped when it closed. */
  _dropped(scanId) {
    this._droppedCount = (this._droppedCount ?? 0) + 1;
    clearTimeout(this._droppedTimer);
    this._droppedTimer = setTimeout(() => {
      const n = this._droppedCount;
      this._droppedCount = 0;
      this.notify(`${n} action${n === 1 ? "" : "s"} made on scan ${scanId || "—"} not applied: that scan is closed`, "warn");
    }, 0);
  }
}

const app = new App();
app.start().catch((err) => app.notifyError(err));
