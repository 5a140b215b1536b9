// The product's ring view (its sides flattened into a ring), large, with the reference photo;
// a click on the ring chooses the face that must point in the place direction, stores it on the
// server and closes the view. The chosen face is marked on the ring and on a small copy of it in
// the side panel (FaceIndicator).

const MARK_KEY = "pickgrid.face."; // + product id: {x, y, rotation} of the click that chose the face
const SAME_RAD = 1e-6;

/** Where on the ring image (pixels) the product's chosen face is marked; null when unknown. */
export function faceMark(product) {
  const r = product?.requested_rotation;
  if (r === null || r === undefined) return null;
  if (Array.isArray(product.ring_marker)) return { x: product.ring_marker[0], y: product.ring_marker[1] };
  try {
    const saved = JSON.parse(localStorage.getItem(MARK_KEY + product.id) ?? "null");
    if (saved && Math.abs(saved.rotation - r) < SAME_RAD) return { x: saved.x, y: saved.y };
  } catch {
    /* a corrupt entry: no mark */
  }
  return null;
}

function rememberMark(product, x, y) {
  try {
    localStorage.setItem(MARK_KEY + product.id, JSON.stringify({ x, y, rotation: product.requested_rotation }));
  } catch {
    /* storage disabled: the face itself is on the server */
  }
}

/**
 * Place `marker` over `img` at ring pixel `mark` (percentages, so it follows the image's size), and
 * `ray` (optional) from the ring's centre through it, out to the image's edge.
 */
function placeMark(marker, img, mark, ray = null) {
  marker.hidden = !mark || !img.naturalWidth;
  if (ray) ray.hidden = marker.hidden;
  if (marker.hidden) return;
  const w = img.naturalWidth;
  const h = img.naturalHeight;
  marker.style.left = `${(100 * (mark.x + 0.5)) / w}%`;
  marker.style.top = `${(100 * (mark.y + 0.5)) / h}%`;
  if (ray) {
    const angle = Math.atan2(mark.y - (h - 1) / 2, mark.x - (w - 1) / 2);
    ray.style.transform = `rotate(${angle}rad)`;
  }
}

export const degrees = (rad) => `${rad > 0 ? "+" : ""}${Math.round((rad * 180) / Math.PI)}°`;

export class RingPanel extends EventTarget {
  /** @param {{root: HTMLElement, api, notify: (msg, kind) => void}} options */
  constructor({ root, api, notify }) {
    super();
    this.root = root;
    this.api = api;
    this.notify = notify;
    this.product = null;
    this.img = root.querySelector("img.ring");
    this.ref = root.querySelector("img.reference");
    this.marker = root.querySelector(".ring-marker");
    this.ray = root.querySelector(".ring-ray");
    this.caption = root.querySelector(".ring-caption");
    this._images = new Map(); // product id -> ring image (blob URL)
    this.img.addEventListener("click", (ev) => this._choose(ev));
  }

  get open() {
    return !this.root.hidden;
  }

  /** The product's ring image, fetched once per page. */
  ringImage(product) {
    if (!this._images.has(product.id)) {
      const loading = this.api.image(`/api/products/${product.id}/ring.png`);
      loading.catch(() => this._images.delete(product.id));
      this._images.set(product.id, loading);
    }
    return this._images.get(product.id);
  }

  /** @param {{offer?: string|null}} o offer: opened by auto-orientation (not by the labeller), with this hint */
  async show(product, { offer = null } = {}) {
    if (!product) {
      this.notify("this scan names no product: no ring view", "warn");
      return;
    }
    this.product = product;
    this.root.hidden = false;
    this.root.dataset.offer = offer ? "yes" : "no";
    this.caption.textContent = offer
      ? `Auto-orientation: no face of ${product.name} is chosen yet. Click the side that must face the place direction (${offer}).`
      : `${product.name}: click the side that must face the place direction`;
    this.marker.hidden = true;
    this.ray.hidden = true;
    try {
      const img = await this.ringImage(product);
      this.img.src = img.src;
      if (!this.img.complete) await this.img.decode();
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
    this.dispatchEvent(new Event("close"));
  }

  _showRotation() {
    const r = this.product?.requested_rotation;
    this.root.querySelector(".ring-rotation").textContent =
      r === null || r === undefined ? "no face chosen yet" : `chosen rotation: ${degrees(r)} (marked on the ring)`;
    placeMark(this.marker, this.img, faceMark(this.product), this.ray);
  }

  async _choose(ev) {
    if (!this.product || !this.img.naturalWidth) return;
    const r = this.img.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * this.img.naturalWidth - 0.5;
    const y = ((ev.clientY - r.top) / r.height) * this.img.naturalHeight - 0.5;
    try {
      this.product = await this.api.put(`/api/products/${this.product.id}/face`, { ring_x: x, ring_y: y });
    } catch (err) {
      this.notify(`could not set the face: ${err.message}`, "error");
      return;
    }
    rememberMark(this.product, x, y);
    this._showRotation();
    this.notify(`face of ${this.product.name} chosen: rotation ${degrees(this.product.requested_rotation)}`, "ok");
    this.dispatchEvent(new CustomEvent("face", { detail: this.product }));
    this.hide();
  }
}

/** The chosen face in the side panel: a small ring with its mark and the rotation, a button to change it. */
export class FaceIndicator {
  /** @param {{root: HTMLElement, ring: RingPanel}} o */
  constructor({ root, ring }) {
    this.root = root;
    this.ring = ring;
    this.img = root.querySelector("img");
    this.dot = root.querySelector(".face-dot");
    this.text = root.querySelector(".face-text");
  }

  /** Show `product`'s face; hidden when auto-orientation is off or the product has no model. */
  async show(product, enabled, key) {
    const relevant = enabled && product?.has_model;
    this.root.hidden = !relevant;
    if (!relevant) return;
    const r = product.requested_rotation;
    const chosen = r !== null && r !== undefined;
    this.root.dataset.chosen = chosen ? "yes" : "no";
    this.text.textContent = chosen ? `face ${degrees(r)} · change: ${key}` : `face not chosen · ${key}`;
    this.root.title = chosen ? `the chosen face of ${product.name}; ${key} then a click changes it` : `choose the face of ${product.name}: ${key}`;
    try {
      const img = await this.ring.ringImage(product);
      this.img.src = img.src;
      if (!this.img.complete) await this.img.decode();
      placeMark(this.dot, this.img, faceMark(product));
    } catch {
      this.img.removeAttribute("src");
      this.dot.hidden = true;
    }
  }
}
