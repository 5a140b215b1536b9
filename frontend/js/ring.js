// The product's ring view (its sides flattened into a ring), large, with the reference photo;
// a click on the ring chooses the face that must point in the place direction.

export class RingPanel {
  /** @param {{root: HTMLElement, api, notify: (msg, kind) => void}} options */
  constructor({ root, api, notify }) {
    this.root = root;
    this.api = api;
    this.notify = notify;
    this.product = null;
    this.img = root.querySelector("img.ring");
    this.ref = root.querySelector("img.reference");
    this.marker = root.querySelector(".ring-marker");
    this.caption = root.querySelector(".ring-caption");
    this.img.addEventListener("click", (ev) => this._choose(ev));
  }

  get open() {
    return !this.root.hidden;
  }

  async show(product) {
    if (!product) {
      this.notify("this scan names no product: no ring view", "warn");
      return;
    }
    this.product = product;
    this.root.hidden = false;
    this.caption.textContent = `${product.name}: click the side that must face the place direction`;
    this.marker.hidden = true;
    try {
      const img = await this.api.image(`/api/products/${product.id}/ring.png`);
      this.img.src = img.src;
    } catch (err) {
      this.img.removeAttribute("src");
      this.caption.textContent = `${product.name}: no ring view yet (${err.message})`;
    }
    this.ref.hidden = true;
    if (product.reference_image) {
      try {
        const ref = await this.api.image(product.reference_image);
        this.ref.src = ref.src;
        this.ref.hidden = false;
      } catch {
        /* no reference photo */
      }
    }
    this._showRotation();
  }

  hide() {
    this.root.hidden = true;
  }

  _showRotation() {
    const r = this.product?.requested_rotation;
    this.root.querySelector(".ring-rotation").textContent =
      r === null || r === undefined ? "no face chosen yet" : `chosen rotation: ${((r * 180) / Math.PI).toFixed(0)}°`;
  }

  async _choose(ev) {
    if (!this.product || !this.img.naturalWidth) return;
    const r = this.img.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * this.img.naturalWidth;
    const y = ((ev.clientY - r.top) / r.height) * this.img.naturalHeight;
    this.marker.style.left = `${ev.clientX - r.left}px`;
    this.marker.style.top = `${ev.clientY - r.top}px`;
    this.marker.hidden = false;
    try {
      this.product = await this.api.put(`/api/products/${this.product.id}/face`, { ring_x: x, ring_y: y });
      this._showRotation();
      this.notify("face chosen", "ok");
      this.root.dispatchEvent(new CustomEvent("face", { detail: this.product }));
    } catch (err) {
      this.notify(`could not set the face: ${err.message}`, "error");
    }
  }
}
