// Signing in: the token comes from the sign-in link (`?token=`, then taken out of the address bar)
// or from this browser's storage; without one, the sign-in form asks for it.

const TOKEN_KEY = "pickgrid.token";

/** The labeller's token, or null. A token in the address bar is kept and removed from the URL. */
export function takeToken() {
  const params = new URLSearchParams(location.search);
  const fromUrl = params.get("token");
  if (fromUrl) {
    localStorage.setItem(TOKEN_KEY, fromUrl);
    params.delete("token");
    const rest = params.toString();
    history.replaceState(null, "", `${location.pathname}${rest ? `?${rest}` : ""}${location.hash}`);
    return fromUrl;
  }
  return localStorage.getItem(TOKEN_KEY);
}

/** The token was not accepted: forget it. */
export function forgetToken() {
  localStorage.removeItem(TOKEN_KEY);
}

/** Show the sign-in form (with `message`); submitting it stores the token and reloads the page. */
export function showSignIn(message = "") {
  const form = document.querySelector("#signin");
  form.hidden = false;
  document.querySelector("#signin-message").textContent = message;
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    localStorage.setItem(TOKEN_KEY, document.querySelector("#signin-token").value.trim());
    location.reload();
  });
}
