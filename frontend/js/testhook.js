// window.pickgridTest: what the browser tests (tests/browser/) may ask the page, and nothing more.
// Queries return copies (changing them changes nothing); the one action is the same as a key press.
//
//   settled()            true when no labeller action, label write or render is outstanding
//   scanId()             id of the scan fully shown, or null
//   labels()             the open scan's labels [{id, kind, u, v, yaw, status, source, grid_index}]
//   selection()          ids of the selected labels
//   grid()               {grid, version, enabled} of the grid tool, or null without a scan
//   arrival()            {status, reason, notice, offers: [{u, v, yaw, score, source}]} of the suggestions
//                        on arrival (GET /suggestions as last fetched; status null: not fetched yet), or null
//   suggestions()        the suggested labels [{id, u, v, yaw, source, score, low}]: source "grid" (score
//                        null) for the grid's, "repeat" or "model:<version>" for those offered on arrival
//   keymap()             {action: key} in use
//   viewScale()          CSS pixels per image pixel of the canvas view
//   outcomes()           the robot's results shown on the labels [{label_id, success, ...}]
//   imageToClient(u, v)  page coordinates {x, y} of image pixel (u, v), to click there
//   dispatch(action)     run an action as its key or button would

const copy = (value) => (value === undefined ? null : JSON.parse(JSON.stringify(value)));

export function installTestHook(app) {
  const { state } = app;
  window.pickgridTest = Object.freeze({
    settled: () => state.pending === 0 && !app.views.dirty,
    scanId: () => state.shown,
    labels: () => copy(state.labelList()),
    selection: () => [...state.selection],
    grid: () => (state.grid ? copy({ grid: state.grid.grid, version: state.grid.version, enabled: state.grid.enabled }) : null),
    arrival: () => {
      const a = state.arrival;
      return a ? copy({ status: a.status, reason: a.reason, notice: a.noticeText(), offers: a.offers }) : null;
    },
    suggestions: () =>
      copy(
        state.labelList().filter((l) => l.status === "suggested").map((l) => {
          const info = state.arrival?.infoFor(l) ?? null;
          const score = info?.score ?? null;
          return { id: l.id, u: l.u, v: l.v, yaw: l.yaw, source: info?.source ?? "grid", score, low: state.arrival?.isLow(l) ?? false };
        }),
      ),
    keymap: () => state.keymap.toJSON(),
    viewScale: () => app.canvas.view.scale,
    outcomes: () => copy([...app.canvas.outcomes.values()]),
    imageToClient: (u, v) => app.canvas.imageToClient(u, v),
    dispatch: (action) => app.dispatch(action),
  });
}
