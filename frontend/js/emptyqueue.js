// The annotator when no scan waits: in place of the canvas, a note that says so and what happens
// next (a new scan opens by itself), instead of an empty canvas under the last scan's header.

const NOTE = [
  ["h2", "No scan is waiting for you"],
  ["p", "Every scan has been labelled, or someone else is labelling it."],
  ["p", "What happens next: when the robot uploads a new scan, it opens here by itself; there is no need to reload. Meanwhile the day's numbers are on "],
];

function note() {
  const box = document.createElement("section");
  box.id = "empty-queue";
  box.setAttribute("role", "status");
  for (const [tag, text] of NOTE) {
    const node = document.createElement(tag);
    node.textContent = text;
    box.append(node);
  }
  const link = document.createElement("a");
  link.href = "/apm";
  link.textContent = "the numbers page";
  box.lastChild.append(link, ".");
  return box;
}

/** Show the empty-queue note over the annotator's work area (`main`). */
export function showEmptyQueue(main = document.querySelector("main")) {
  if (!main.querySelector("#empty-queue")) main.prepend(note());
  main.dataset.empty = "yes";
  document.body.dataset.queue = "empty";
}

/** A scan is open again: the note goes. */
export function hideEmptyQueue(main = document.querySelector("main")) {
  delete main.dataset.empty;
  delete document.body.dataset.queue;
}
