// Auto-orientation: the ring view is offered for a modelled product whose face is not chosen yet;
// `f` opens it to choose or change the face, `A` switches auto-orientation off and on (remembered).

import { prettyKey } from "../keymap.js";

export const ORIENT_KEY = "pickgrid.orient"; // "off" when the labeller switched auto-orientation off

export class OrientationHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
    this.ring = app.ring;
    this._later = new Set(); // products whose offered ring view the labeller closed without choosing
    this.ring.addEventListener("face", (ev) => this.faceChosen(ev.detail));
    this.ring.addEventListener("close", () => {
      if (this.ring.root.dataset.offer === "yes" && this.ring.product) this._later.add(String(this.ring.product.id));
    });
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

  /** With auto-orientation on, a modelled product without a chosen face gets the ring view offered. */
  async offerFace() {
    const product = this.state.scan?.product;
    if (!this.state.orient || !product?.has_model || product.requested_rotation != null) return;
    if (this._later.has(String(product.id)) || this.ring.open) return;
    const later = prettyKey(this.state.keymap.keyFor("label.deselect"));
    const off = prettyKey(this.state.keymap.keyFor("orient.mode"));
    await this.ring.show(product, { offer: `${later}: later · ${off}: auto-orientation off` });
  }

  /** A face was chosen for `product` (here or elsewhere): the open scan's product shows it. */
  faceChosen(product) {
    const scan = this.state.scan;
    if (scan?.product && String(scan.product.id) === String(product.id)) {
      this.state.set({ scan: { ...scan, product: { ...scan.product, ...product } } });
    }
  }

  async toggle() {
    const orient = !this.state.orient;
    this.state.set({ orient });
    localStorage.setItem(ORIENT_KEY, orient ? "on" : "off");
    if (orient) this._later.clear();
    else if (this.ring.open && this.ring.root.dataset.offer === "yes") this.ring.hide();
    await this.app.queue.event("tools");
    if (orient) await this.offerFace();
  }
}
