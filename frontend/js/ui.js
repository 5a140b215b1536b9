// Small DOM helpers: the toolbar of action buttons, the help overlay with the key map, toasts.

import { ACTIONS, keyFromEvent, prettyKey } from "./keymap.js";

const SHORT = {
  "grid.suggest": "Suggest", "grid.up": "↑", "grid.down": "↓", "grid.left": "←", "grid.right": "→",
  "grid.rotate_cw": "⟳", "grid.rotate_ccw": "⟲", "grid.yaw_cw": "Yaw ⟳", "grid.yaw_ccw": "Yaw ⟲",
  "grid.grow_1": "Step1 +", "grid.shrink_1": "Step1 −", "grid.grow_2": "Step2 +", "grid.shrink_2": "Step2 −",
  "grid.add_col": "Col +", "grid.remove_col": "Col −", "grid.add_row": "Row +", "grid.remove_row": "Row −",
  "grid.next": "Next", "grid.prev": "Prev", "grid.accept": "Accept", "grid.reject": "Reject",
  "grid.accept_all": "Accept all", "grid.accept_all_low": "Accept all + ?", "grid.reject_all": "Reject all", "grid.save_template": "Save tmpl",
  "grid.load_template": "Load tmpl", "grid.clear": "Clear", "grid.mode": "Grid mode",
  "label.delete": "Delete", "label.delete_alt": "Delete", "label.rotate_cw": "Turn ⟳",
  "label.rotate_ccw": "Turn ⟲", "label.kind": "Pick/Place", "label.deselect": "Deselect",
  "edit.undo": "Undo", "edit.redo": "Redo", "view.zoom_in": "Zoom +", "view.zoom_out": "Zoom −",
  "view.fit": "Fit", "view.depth": "Depth", "view.help": "Help ?", "orient.ring": "Ring view",
  "orient.mode": "Auto-orient", "scan.submit": "Submit ▶", "scan.skip": "Skip",
  "scan.reopen": "Reopen last",
};

/** The action's name in words, short where a button has one ("Accept all"). */
export function actionName(id) {
  return SHORT[id] && /[a-z]{3}/i.test(SHORT[id]) ? SHORT[id].replace(/ [▶?]$/, "") : (ACTIONS.find((a) => a.id === id)?.label ?? id);
}

/** Actions with a second key that needs no button of its own. */
const ALTERNATIVES = new Set(["label.delete_alt", "edit.redo_alt"]);

/** The on/off tools: their buttons carry aria-pressed and show the state in words. */
export const TOGGLES = ["grid.mode", "label.kind", "view.depth", "orient.mode"];

/**
 * Fill `root` with one button per action, grouped; each button carries data-action.
 * @param {{only?: string[], except?: string[]}} o groups to show (default all)
 */
export function renderToolbar(root, keymap, { only = null, except = [] } = {}) {
  const groups = new Map();
  for (const a of ACTIONS) {
    if (ALTERNATIVES.has(a.id)) continue; // same as another action
    if ((only && !only.includes(a.group)) || except.includes(a.group)) continue;
    if (!groups.has(a.group)) groups.set(a.group, []);
    groups.get(a.group).push(a);
  }
  root.replaceChildren(
    ...[...groups].map(([group, actions]) => {
      const box = document.createElement("fieldset");
      box.dataset.group = group;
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
        b.append(SHORT[a.id] ?? a.label, " ");
        if (TOGGLES.includes(a.id)) {
          const state = document.createElement("span");
          state.className = "toggle-state";
          b.append(state, " ");
        }
        b.append(k);
        box.append(b);
      }
      return box;
    }),
  );
}

/**
 * Show whether each toggle is on: aria-pressed and a word on its button.
 * @param {Record<string, {on: boolean, text: string}>} states action id -> its state
 */
export function showToggles(root, states) {
  for (const [id, { on, text }] of Object.entries(states)) {
    for (const b of root.querySelectorAll(`[data-action="${id}"]`)) {
      b.setAttribute("aria-pressed", String(on));
      const span = b.querySelector(".toggle-state");
      if (span) span.textContent = text;
    }
  }
}

/** Mouse gestures on the scan, for the help overlay. */
export const MOUSE = [
  ["click", "new label, also a grid seed (uses the last yaw)"],
  ["drag from an empty spot", "new label, the drag sets its yaw"],
  ["click a label", "select it (shift-click: add to the selection)"],
  ["drag a selected label", "move the selection"],
  ["drag a selected arrow tip", "turn the selection"],
  ["shift-drag", "box select"],
  ["ctrl- or alt-drag", "lasso select"],
  ["wheel", "zoom at the cursor"],
  ["right-drag or space-drag", "pan"],
  ["region list: click / hover", "select / point at the label on the scan"],
];

/** Words for key glyphs that look alike ("0" and "O", "l" and "I"). */
const LOOKALIKE = { 0: "zero", O: "capital O", o: "small o", 1: "one", l: "small L", I: "capital i" };

/** A <kbd> for `key`, with words under a glyph that looks like another one. */
function kbdFor(key) {
  const kbd = document.createElement("kbd");
  kbd.textContent = prettyKey(key);
  const hint = LOOKALIKE[key] ?? (/^[A-Z]$/.test(key ?? "") ? `capital ${key}` : null);
  if (!hint) return [kbd];
  const small = document.createElement("small");
  small.className = "key-hint";
  small.textContent = ` ${hint}`;
  return [kbd, small];
}

function helpGroup(name, rows) {
  const section = document.createElement("section");
  section.className = "help-group";
  section.dataset.group = name;
  const h = document.createElement("h3");
  h.textContent = name;
  const table = document.createElement("table");
  const tbody = document.createElement("tbody");
  tbody.append(...rows);
  table.append(tbody);
  section.append(h, table);
  section.hidden = rows.every((r) => r.hidden);
  return section;
}

const matches = (query, ...texts) => !query || texts.some((t) => t.toLowerCase().includes(query));

/**
 * Fill the help: every action by group with its key and a button to remap it, and the mouse
 * gestures; `query` (lower case) hides rows that do not mention it.
 */
export function renderHelp(root, keymap, capturing, query = "") {
  const groups = new Map();
  for (const a of ACTIONS) {
    const tr = document.createElement("tr");
    tr.dataset.actionRow = a.id;
    const label = document.createElement("td");
    label.textContent = a.label;
    const key = document.createElement("td");
    if (capturing === a.id) key.textContent = "press a key… (Esc cancels)";
    else key.append(...kbdFor(keymap.keyFor(a.id)));
    const change = document.createElement("td");
    const b = document.createElement("button");
    b.type = "button";
    b.dataset.remap = a.id;
    b.textContent = "change";
    change.append(b);
    tr.append(label, key, change);
    tr.hidden = !matches(query, a.label, a.group, prettyKey(keymap.keyFor(a.id)), actionName(a.id));
    if (!groups.has(a.group)) groups.set(a.group, []);
    groups.get(a.group).push(tr);
  }
  const mouse = MOUSE.map(([gesture, what]) => {
    const tr = document.createElement("tr");
    const g = document.createElement("td");
    g.textContent = what;
    const k = document.createElement("td");
    k.className = "gesture";
    k.textContent = gesture;
    tr.append(g, k, document.createElement("td"));
    tr.hidden = !matches(query, gesture, what, "mouse");
    return tr;
  });
  root.replaceChildren(...[...groups].map(([name, rows]) => helpGroup(name, rows)), helpGroup("Mouse", mouse));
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
 * @param {{count: number, low?: number, keys: {accept: string, asis: string}}} o  low: how many of
 *   them are of low confidence (suggestions on arrival)
 * @returns {Promise<"accept"|"asis"|null>} null: go back
 */
export function askSubmit(root, { count, low = 0, keys }) {
  root.querySelector(".submit-count").textContent =
    `${count} suggestion${count === 1 ? " is" : "s are"} not reviewed yet` + (low ? ` (${low} of low confidence)` : "");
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
