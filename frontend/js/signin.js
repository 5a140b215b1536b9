// The token form of pages other than the annotator (the numbers page): shown when there is no token
// or the server did not accept it; the token is kept in this browser like the annotator keeps it.

export const TOKEN_KEY = "pickgrid.token";

/** Show `form` (its input named "token") with `message`; a submitted token is kept, then `reload()`. */
export function showTokenForm(form, message = "", { storage = localStorage, reload = () => location.reload() } = {}) {
  form.hidden = false;
  form.querySelector("[data-message]").textContent = message;
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const token = form.querySelector("input[name=token]").value.trim();
    if (!token) return;
    storage.setItem(TOKEN_KEY, token);
    reload();
  });
  form.querySelector("input[name=token]").focus();
}
