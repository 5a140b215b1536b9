// Image <-> screen transform of the canvas view: screen = image * scale + offset (CSS pixels).

export const MIN_SCALE = 0.05;
export const MAX_SCALE = 40;

export class ViewTransform {
  constructor({ scale = 1, tx = 0, ty = 0 } = {}) {
    this.scale = scale;
    this.tx = tx;
    this.ty = ty;
  }

  /** @param {{u: number, v: number}} p image pixel -> {x, y} CSS pixel in the canvas */
  toScreen(p) {
    return { x: p.u * this.scale + this.tx, y: p.v * this.scale + this.ty };
  }

  /** @param {{x: number, y: number}} p CSS pixel in the canvas -> {u, v} image pixel */
  toImage(p) {
    return { u: (p.x - this.tx) / this.scale, v: (p.y - this.ty) / this.scale };
  }

  /** Zoom by factor keeping the image point under screen point `at` fixed. */
  zoomAt(factor, at) {
    const before = this.toImage(at);
    this.scale = Math.min(MAX_SCALE, Math.max(MIN_SCALE, this.scale * factor));
    this.tx = at.x - before.u * this.scale;
    this.ty = at.y - before.v * this.scale;
  }

  panBy(dx, dy) {
    this.tx += dx;
    this.ty += dy;
  }

  /** Fit an image of width x height pixels centred into a view of viewWidth x viewHeight CSS pixels. */
  fit(width, height, viewWidth, viewHeight, margin = 8) {
    if (!(width > 0 && height > 0)) throw new Error(`expected a positive image size, got ${width}x${height}`);
    const s = Math.min((viewWidth - 2 * margin) / width, (viewHeight - 2 * margin) / height);
    this.scale = Math.min(MAX_SCALE, Math.max(MIN_SCALE, s));
    this.tx = (viewWidth - width * this.scale) / 2;
    this.ty = (viewHeight - height * this.scale) / 2;
  }

  /**
   * Fit the image box [u0, u1] x [v0, v1] (pixels) centred into the view, never zooming in past
   * `maxScale` (a tray of a few labels is not blown up to fill the screen).
   */
  fitBox({ u0, v0, u1, v1 }, viewWidth, viewHeight, { margin = 40, maxScale = 4 } = {}) {
    const w = Math.max(1, u1 - u0);
    const h = Math.max(1, v1 - v0);
    const s = Math.min((viewWidth - 2 * margin) / w, (viewHeight - 2 * margin) / h, maxScale);
    this.scale = Math.min(MAX_SCALE, Math.max(MIN_SCALE, s));
    this.tx = viewWidth / 2 - ((u0 + u1) / 2) * this.scale;
    this.ty = viewHeight / 2 - ((v0 + v1) / 2) * this.scale;
  }
}
