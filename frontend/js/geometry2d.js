// Pure 2-D helpers on image pixels: angles, hit-testing, box and lasso selection, group moves.
// Points are {u, v} image pixels (column, row); yaw is the marker arrow's angle in the image,
// atan2(dv, du), radians wrapped to (-pi, pi].

/** Wrap an angle to (-pi, pi]. */
export function wrapAngle(a) {
  const w = a - 2 * Math.PI * Math.floor((a + Math.PI) / (2 * Math.PI));
  return w === -Math.PI ? Math.PI : w;
}

/** Yaw of a drag from `from` to `to` (image pixels). */
export function yawFromDrag(from, to) {
  return wrapAngle(Math.atan2(to.v - from.v, to.u - from.u));
}

/**
 * The label nearest to a screen point within radius CSS pixels.
 * @param {Array<{id, u, v}>} labels
 * @param {{x, y}} point CSS pixels
 * @param {(p: {u, v}) => {x, y}} toScreen
 * @param {number} radius CSS pixels
 * @returns {*} the label or null
 */
export function hitTest(labels, point, toScreen, radius) {
  let best = null;
  let bestDist = radius;
  for (const label of labels) {
    const s = toScreen(label);
    const d = Math.hypot(s.x - point.x, s.y - point.y);
    if (d <= bestDist) {
      best = label;
      bestDist = d;
    }
  }
  return best;
}

/** Screen position of a label's arrow tip, `length` CSS pixels from its centre. */
export function arrowTip(label, toScreen, length) {
  const s = toScreen(label);
  return { x: s.x + length * Math.cos(label.yaw), y: s.y + length * Math.sin(label.yaw) };
}

/** True when p lies in the axis-aligned box spanned by corners a and b (any order). */
export function inBox(p, a, b) {
  return (
    p.u >= Math.min(a.u, b.u) && p.u <= Math.max(a.u, b.u) &&
    p.v >= Math.min(a.v, b.v) && p.v <= Math.max(a.v, b.v)
  );
}

/** True when p lies inside the polygon (even-odd rule); polygon: Array<{u, v}>, 3 or more. */
export function inPolygon(p, polygon) {
  if (polygon.length < 3) return false;
  let inside = false;
  for (let i = 0, j = polygon.length - 1; i < polygon.length; j = i++) {
    const a = polygon[i];
    const b = polygon[j];
    if ((a.v > p.v) !== (b.v > p.v) && p.u < ((b.u - a.u) * (p.v - a.v)) / (b.v - a.v) + a.u) {
      inside = !inside;
    }
  }
  return inside;
}

/** Ids of the labels inside the box from a to b. */
export function selectInBox(labels, a, b) {
  return labels.filter((l) => inBox(l, a, b)).map((l) => l.id);
}

/** Ids of the labels inside the lasso polygon. */
export function selectInPolygon(labels, polygon) {
  return labels.filter((l) => inPolygon(l, polygon)).map((l) => l.id);
}

/** Changes moving every label by (du, dv) pixels: [{id, u, v}]. */
export function moveLabels(labels, du, dv) {
  return labels.map((l) => ({ id: l.id, u: l.u + du, v: l.v + dv }));
}

/** Changes turning every label's yaw by dyaw radians: [{id, yaw}]. */
export function turnLabels(labels, dyaw) {
  return labels.map((l) => ({ id: l.id, yaw: wrapAngle(l.yaw + dyaw) }));
}

/**
 * Suggestions that do not sit on an existing label: a suggestion within radius pixels of a
 * label in `existing` is dropped (the labeller already marked that cell).
 */
export function freshSuggestions(suggestions, existing, radius) {
  return suggestions.filter((s) => !existing.some((l) => Math.hypot(l.u - s.u, l.v - s.v) < radius));
}

/** Smallest pixel distance between two suggestions (Infinity for fewer than two). */
export function minSpacing(points) {
  let best = Infinity;
  for (let i = 0; i < points.length; i++) {
    for (let j = i + 1; j < points.length; j++) {
      best = Math.min(best, Math.hypot(points[i].u - points[j].u, points[i].v - points[j].v));
    }
  }
  return best;
}
