// Sign-in by link (`?token=T`, for kiosks and tests): keep the token, then take it out of the address
// bar so that it is not left in the history, bookmarks, screenshots or a Referer.

/** The address without its `token` query parameter: @returns {string} path + rest of query + hash */
export function addressWithoutToken(pathname, search, hash) {
  const params = new URLSearchParams(search);
  params.delete("token");
  const rest = params.toString();
  return `${pathname}${rest ? `?${rest}` : ""}${hash}`;
}

/** The token from `?token=` (stored under `key` and removed from the address), else the stored one. */
export function takeUrlToken(key, loc = location, hist = history, storage = localStorage) {
  const fromUrl = new URLSearchParams(loc.search).get("token");
  if (!fromUrl) return storage.getItem(key);
  storage.setItem(key, fromUrl);
  hist.replaceState(null, "", addressWithoutToken(loc.pathname, loc.search, loc.hash));
  return fromUrl;
}
