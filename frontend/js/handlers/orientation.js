// Auto-orientation: the ring view opens on demand (`f` or the face button in the side panel), never
// by itself; with auto-orientation on, a modelled product without a face says so in the panel.
// A face chosen here is undoable (Ctrl+Z puts the previous face back, or none); `A` switches
// auto-orientation off and on (remembered).

import { prettyKey } from "../keymap.js";
import { degrees } from "../ring.js";

export const ORIENT_KEY = "pickgrid.orient"; // "off" when the labeller switched auto-orientation off

export class OrientationHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    this.ring = app.ring;
    this._told = new Set(); // products whose missing face the labeller was told about
    this.ring.addEventListener("face", (ev) => this._chosenHere(ev.detail));
    document.querySelector("#ring-close").addEventListener("click", () => this.ring.hide());
  }

  actions() {
    return {
      "orient.ring": () => (this.ring.open ? this.ring.hide() : this.ring.show(this.state.scan.product)),
      "orient.mode": () => this.toggle(),
    };
  }

  onLive(event) {
    if (event.type === "product.updated" && String(this.state.scan?.product?.id) === String(event.product_id)) {
      // someone chose a face for this scan's product: show it without waiting for the next scan
      this.app.api.get(`/api/products/${event.product_id}`).then((product) => this.faceChosen(product)).catch(() => {});
    }
  }

  /** With auto-orientation on, a modelled product without a chosen face is pointed out (once), not forced. */
  async offerFace() {
    const product = this.state.scan?.product;
    if (!this.state.orient || !product?.has_model || product.requested_rotation != null) return;
    if (this._told.has(String(product.id))) return;
    this._told.add(String(product.id));
    const key = prettyKey(this.state.keymap.keyFor("orient.ring"));
    this.app.notify(`${product.name} has no face chosen yet: ${key} opens the ring view to choose it`, "info", 6000);
  }

  /** A face was chosen for `product` (here or elsewhere): the open scan's product shows it. */
  faceChosen(product) {
    const scan = this.state.scan;
    if (scan?.product && String(scan.product.id) === String(product.id)) {
      this.state.set({ scan: { ...scan, product: { ...scan.product, ...product } } });
    }
  }

  /** Chosen in the ring view: shown, and undoable (back to the previous face, or to none). */
  _chosenHere({ product, previous }) {
    this.faceChosen(product);
    const before = previous.requested_rotation ?? null;
    const after = product.requested_rotation;
    this.app.undo.push({
      name: `face of ${product.name}`,
      undo: () => this.setFace(product, before),
      redo: () => this.setFace(product, after),
    });
  }

  /** Store `rotation` (radians, or null: no face) as `product`'s face, for everyone. */
  async setFace(product, rotation) {
    const body = rotation === null ? { clear: true } : { angle: rotation };
    const stored = await this.app.api.put(`/api/products/${product.id}/face`, body);
    this.faceChosen(stored);
    const now = stored.requested_rotation == null ? "no face chosen" : `rotation ${degrees(stored.requested_rotation)}`;
    this.app.notify(`face of ${product.name} is now ${now}`, "info");
  }

  async toggle() {
    const orient = !this.state.orient;
    this.state.set({ orient });
    localStorage.setItem(ORIENT_KEY, orient ? "on" : "off");
    if (orient) this._told.clear();
    await this.app.queue.event("tools");
    if (orient) await this.offerFace();
  }
}
