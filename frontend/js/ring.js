// The product's ring view (its sides flattened into a ring), large, with the reference photo, opened
// on demand. A click on the ring previews the side it chose (beside the reference photo) and asks;
// Enter stores it on the server for everyone and closes the view (Esc takes the click back). The
// chosen face is marked on the ring and on a small copy of it in the side panel (FaceIndicator).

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

/**
 * Draw the ring around ring pixel `mark` into `canvas`, turned so that the ring's outward direction
 * at the mark points up: the side of the product the click chose, upright-ish, as a preview.
 */
function drawSide(canvas, img, mark) {
  const ctx = canvas.getContext("2d");
  const w = img.naturalWidth;
  const h = img.naturalHeight;
  const size = canvas.width;
  ctx.fillStyle = "#000";
  ctx.fillRect(0, 0, size, size);
  if (!w || !mark) return;
  const cx = (w - 1) / 2;
  const cy = (h - 1) / 2;
  const angle = Math.atan2(mark.y - cy, mark.x - cx);
  const band = 0.33 * Math.min(w, h); // the middle of the ring's band of sides, from the centre
  const zoom = size / (0.28 * Math.min(w, h));
  ctx.save();
  ctx.translate(size / 2, size / 2);
  ctx.rotate(-angle - Math.PI / 2);
  ctx.scale(zoom, zoom);
  ctx.drawImage(img, -(cx + band * Math.cos(angle)) - 0.5, -(cy + band * Math.sin(angle)) - 0.5);
  ctx.restore();
}

export const PLACE_DIRECTION =
  "The place direction is where the arrow of a place label points: when the robot puts the product " +
  "down, it turns it so that the side chosen here faces that way.";

export class RingPanel extends EventTarget {
  /**
   * Events: "face" (detail {product, previous}: the face was changed on the server; previous =
   * the product as it was), "close".
   * @param {{root: HTMLElement, api, notify: (msg, kind) => void}} options
   */
  constructor({ root, api, notify }) {
    super();
    this.root = root;
    this.api = api;
    this.notify = notify;
    this.product = null;
    this.pending = null; // {x, y}: the click waiting to be confirmed
    this.img = root.querySelector("img.ring");
    this.ref = root.querySelector("img.reference");
    this.marker = root.querySelector(".ring-marker");
    this.ray = root.querySelector(".ring-ray");
    this.choice = root.querySelector(".ring-choice");
    this.caption = root.querySelector(".ring-caption");
    this.side = root.querySelector("canvas.face-side");
    this.confirmBox = root.querySelector(".ring-confirm");
    this._images = new Map(); // product id -> ring image (blob URL)
    root.querySelector(".ring-explain").textContent = PLACE_DIRECTION;
    this.img.addEventListener("click", (ev) => this._preview(ev));
    root.querySelector("[data-ring=confirm]").addEventListener("click", () => this.confirm());
    root.querySelector("[data-ring=cancel]").addEventListener("click", () => this.cancelPreview());
    document.addEventListener("keydown", (ev) => this._onKey(ev), true); // before the annotator's keys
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

  async show(product) {
    if (!product) {
      this.notify("this scan names no product: no ring view", "warn");
      return;
    }
    this.product = product;
    this.root.hidden = false;
    this.caption.textContent = `${product.name}: click the side that must face the place direction`;
    this.marker.hidden = true;
    this.ray.hidden = true;
    this.cancelPreview();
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
    this.cancelPreview();
    this.root.hidden = true;
    this.dispatchEvent(new Event("close"));
  }

  _showRotation() {
    const r = this.product?.requested_rotation;
    this.root.querySelector(".ring-rotation").textContent =
      r === null || r === undefined ? "no face chosen yet" : `chosen now: rotation ${degrees(r)} (the yellow ring)`;
    placeMark(this.marker, this.img, faceMark(this.product), this.ray);
  }

  /** A click on the ring: show the side it chose (on the ring and beside the reference photo) and ask. */
  _preview(ev) {
    if (!this.product || !this.img.naturalWidth) return;
    const r = this.img.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * this.img.naturalWidth - 0.5;
    const y = ((ev.clientY - r.top) / r.height) * this.img.naturalHeight - 0.5;
    this.pending = { x, y };
    placeMark(this.choice, this.img, this.pending);
    drawSide(this.side, this.img, this.pending);
    this.side.hidden = false;
    const chosen = this.product.requested_rotation != null;
    this.root.querySelector(".ring-question").textContent = chosen
      ? `Change the face of ${this.product.name} for everyone? Every labeller and the robot use the new face from now on (Ctrl+Z undoes it).`
      : `Use this side as the face of ${this.product.name}? It is kept for everyone (Ctrl+Z undoes it).`;
    this.root.querySelector("[data-ring=confirm] .text").textContent = chosen ? "Change it for everyone" : "Use this face";
    this.confirmBox.hidden = false;
  }

  cancelPreview() {
    this.pending = null;
    this.choice.hidden = true;
    this.side.hidden = true;
    this.confirmBox.hidden = true;
  }

  /** Store the previewed face on the server and close the view. */
  async confirm() {
    if (!this.pending || !this.product) return;
    const { x, y } = this.pending;
    this.pending = null; // a second Enter does not send it twice
    const previous = this.product;
    let product;
    try {
      product = await this.api.put(`/api/products/${previous.id}/face`, { ring_x: x, ring_y: y });
    } catch (err) {
      this.notify(`could not set the face: ${err.message}`, "error");
      return;
    }
    this.product = product;
    rememberMark(product, x, y);
    this.notify(`face of ${product.name} chosen: rotation ${degrees(product.requested_rotation)} (Ctrl+Z undoes it)`, "ok");
    this.dispatchEvent(new CustomEvent("face", { detail: { product, previous } }));
    this.hide();
  }

  /** While a choice waits: Enter confirms it, Esc takes it back; no other key reaches the annotator. */
  _onKey(ev) {
    if (!this.open || !this.pending) return;
    if (ev.key === "Enter") this.confirm();
    else if (ev.key === "Escape") this.cancelPreview();
    else return;
    ev.preventDefault();
    ev.stopImmediatePropagation();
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
    this.text.textContent = chosen ? `face ${degrees(r)} · change: ${key}` : `choose the face: ${key} (ring view)`;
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
