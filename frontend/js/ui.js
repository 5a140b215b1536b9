// Small DOM helpers: the toolbar of action buttons, the help overlay with the key map, toasts.

import { ACTIONS, keyFromEvent, prettyKey } from "./keymap.js";

const SHORT = {
  "grid.suggest": "Suggest", "grid.up": "↑", "grid.down": "↓", "grid.left": "←", "grid.right": "→",
  "grid.rotate_cw": "⟳", "grid.rotate_ccw": "⟲", "grid.yaw_cw": "Yaw ⟳", "grid.yaw_ccw": "Yaw ⟲",
  "grid.grow_1": "Step1 +", "grid.shrink_1": "Step1 −", "grid.grow_2": "Step2 +", "grid.shrink_2": "Step2 −",
  "grid.add_col": "Col +", "grid.remove_col": "Col −", "grid.add_row": "Row +", "grid.remove_row": "Row −",
  "grid.next": "Next", "grid.prev": "Prev", "grid.accept": "Accept", "grid.reject": "Reject",
  "grid.accept_all": "Accept all", "grid.reject_all": "Reject all", "grid.save_template": "Save tmpl",
  "grid.load_template": "Load tmpl", "grid.clear": "Clear", "grid.mode": "Grid mode",
  "label.delete": "Delete", "label.delete_alt": "Delete", "label.rotate_cw": "Turn ⟳",
  "label.rotate_ccw": "Turn ⟲", "label.kind": "Pick/Place", "label.deselect": "Deselect",
  "edit.undo": "Undo", "edit.redo": "Redo", "view.zoom_in": "Zoom +", "view.zoom_out": "Zoom −",
  "view.fit": "Fit", "view.depth": "Depth", "view.help": "Help ?", "orient.ring": "Ring view",
  "orient.mode": "Auto-orient", "scan.submit": "Submit ▶", "scan.skip": "Skip",
  "scan.reopen": "Reopen last submitted",
};

/** Fill `root` with one button per action, grouped; each button carries data-action. */
export function renderToolbar(root, keymap) {
  const groups = new Map();
  for (const a of ACTIONS) {
    if (a.id === "label.delete_alt") continue; // same as label.delete
    if (!groups.has(a.group)) groups.set(a.group, []);
    groups.get(a.group).push(a);
  }
  root.replaceChildren(
    ...[...groups].map(([group, actions]) => {
      const box = document.createElement("fieldset");
      const legend = document.createElement("legend");
      legend.textContent = group;
      box.append(legend);
      for (const a of actions) {
        const b = document.createElement("button");
        b.type = "button";
        b.dataset.action = a.id;
        b.title = `${a.label} [${prettyKey(keymap.keyFor(a.id))}]`;
        const k = document.createElement("kbd");
        k.textContent = prettyKey(keymap.keyFor(a.id));
        b.append(SHORT[a.id] ?? a.label, " ", k);
        box.append(b);
      }
      return box;
    }),
  );
}

/** Fill the help table: every action, its key and a button to remap it. */
export function renderHelp(tbody, keymap, capturing) {
  tbody.replaceChildren(
    ...ACTIONS.map((a) => {
      const tr = document.createElement("tr");
      tr.dataset.actionRow = a.id;
      const group = document.createElement("td");
      group.textContent = a.group;
      const label = document.createElement("td");
      label.textContent = a.label;
      const key = document.createElement("td");
      const kbd = document.createElement("kbd");
      kbd.textContent = capturing === a.id ? "press a key… (Esc cancels)" : prettyKey(keymap.keyFor(a.id));
      key.append(kbd);
      const change = document.createElement("td");
      const b = document.createElement("button");
      b.type = "button";
      b.dataset.remap = a.id;
      b.textContent = "change";
      change.append(b);
      tr.append(group, label, key, change);
      return tr;
    }),
  );
}

export class Toasts {
  constructor(root) {
    this.root = root;
  }

  /** @param {"ok"|"info"|"warn"|"error"} kind @param {number} [ms] how long it stays (default by kind) */
  show(message, kind = "info", ms = undefined) {
    const div = document.createElement("div");
    div.className = `toast ${kind}`;
    div.setAttribute("role", kind === "error" ? "alert" : "status");
    div.textContent = message;
    this.root.append(div);
    setTimeout(() => div.remove(), ms ?? (kind === "error" ? 8000 : 3500));
    while (this.root.children.length > 5) this.root.firstChild.remove();
  }
}

/**
 * Ask for a name in the dialog `root` (a form with an input, an OK and a cancel button), prefilled
 * and selected so that Enter accepts it as it is and typing replaces it.
 * @returns {Promise<string|null>} the name, or null when cancelled (Esc or the cancel button)
 */
export function askName(root, { title, value }) {
  const input = root.querySelector("input");
  root.querySelector(".dialog-title").textContent = title;
  input.value = value;
  root.hidden = false;
  input.focus();
  input.select();
  return new Promise((resolve) => {
    const done = (result) => {
      root.hidden = true;
      root.removeEventListener("submit", onSubmit);
      input.removeEventListener("keydown", onKey);
      cancel.removeEventListener("click", onCancel);
      resolve(result);
    };
    const onSubmit = (ev) => {
      ev.preventDefault();
      if (input.value.trim()) done(input.value.trim());
    };
    const onKey = (ev) => {
      if (ev.key === "Escape") {
        ev.preventDefault();
        done(null);
      }
    };
    const onCancel = () => done(null);
    const cancel = root.querySelector("[data-cancel]");
    root.addEventListener("submit", onSubmit);
    input.addEventListener("keydown", onKey);
    cancel.addEventListener("click", onCancel);
  });
}

/**
 * Ask what to do with `count` unreviewed suggestions before a submit, in the dialog `root` (buttons
 * data-choice accept / asis / back). While it is open it takes every key press, so none reaches the
 * key bindings underneath: `keys.accept` accepts all and submits, `keys.asis` submits as is, Esc goes back.
 * @param {{count: number, keys: {accept: string, asis: string}}} o
 * @returns {Promise<"accept"|"asis"|null>} null: go back
 */
export function askSubmit(root, { count, keys }) {
  root.querySelector(".submit-count").textContent =
    `${count} suggestion${count === 1 ? " is" : "s are"} not reviewed yet`;
  for (const kbd of root.querySelectorAll("kbd[data-key]")) kbd.textContent = prettyKey(keys[kbd.dataset.key]);
  root.hidden = false;
  return new Promise((resolve) => {
    const done = (choice) => {
      root.hidden = true;
      document.removeEventListener("keydown", onKey, true);
      root.removeEventListener("click", onClick);
      resolve(choice);
    };
    const onKey = (ev) => {
      const key = keyFromEvent(ev);
      if (!key) return;
      ev.preventDefault();
      ev.stopImmediatePropagation();
      if (key === "Escape") done(null);
      else if (key === keys.accept) done("accept");
      else if (key === keys.asis) done("asis");
    };
    const onClick = (ev) => {
      const button = ev.target.closest("[data-choice]");
      if (!button) return;
      button.blur();
      done(button.dataset.choice === "back" ? null : button.dataset.choice);
    };
    document.addEventListener("keydown", onKey, true); // before the annotator's own key handler
    root.addEventListener("click", onClick);
  });
}
