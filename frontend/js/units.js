// Numbers as a person reads them: "8 min 37 s", "4.2 per min", "83 %"; and "no data" where there is
// nothing to count (never a 0 that was not measured). Pure functions, tested alone.

export const NO_DATA = "no data";

const known = (x) => typeof x === "number" && Number.isFinite(x);

/** Seconds as "42 s", "8 min 37 s", "2 h 5 min" (under 10 s: one decimal, "3.4 s"). */
export function formatDuration(seconds) {
  if (!known(seconds) || seconds < 0) return NO_DATA;
  if (seconds < 10) return `${trim(seconds.toFixed(1))} s`;
  const whole = Math.round(seconds);
  const h = Math.floor(whole / 3600);
  const min = Math.floor((whole % 3600) / 60);
  const s = whole % 60;
  if (h) return min ? `${h} h ${min} min` : `${h} h`;
  if (min) return s ? `${min} min ${s} s` : `${min} min`;
  return `${s} s`;
}

/** A rate per minute, "4.2 per min" (two significant digits below 10). */
export function formatPerMinute(rate) {
  if (!known(rate)) return NO_DATA;
  return `${formatNumber(rate)} per min`;
}

/** A share 0..1 as "83 %" ("no data" without a denominator). */
export function formatShare(part, whole) {
  if (!known(part) || !known(whole) || whole <= 0) return NO_DATA;
  return `${Math.round((100 * part) / whole)} %`;
}

/** A count or measure without trailing noise: 12, 4.2, 0.35. */
export function formatNumber(x) {
  if (!known(x)) return NO_DATA;
  if (Math.abs(x) >= 10 || Number.isInteger(x)) return String(Math.round(x));
  return trim(x.toPrecision(2));
}

/** `part / whole`, or null when there is no whole to divide by. */
export function ratio(part, whole) {
  return known(part) && known(whole) && whole > 0 ? part / whole : null;
}

/** Bytes as "340 kB", "2.1 MB". */
export function formatBytes(n) {
  if (!known(n) || n < 0) return NO_DATA;
  if (n < 1000) return `${n} B`;
  if (n < 1e6) return `${formatNumber(n / 1e3)} kB`;
  return `${formatNumber(n / 1e6)} MB`;
}

function trim(text) {
  return text.includes(".") ? text.replace(/\.?0+$/, "") : text;
}
