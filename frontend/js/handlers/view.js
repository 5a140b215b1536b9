// The view: zoom, fit, the depth overlay, the help overlay.

const ZOOM_STEP = 1.25;

export class ViewHandler {
  /** @param {App} app */
  constructor(app) {
    this.app = app;
    this.state = app.state;
  }

  actions() {
    const canvas = this.app.canvas;
    return {
      "view.zoom_in": () => canvas.zoom(ZOOM_STEP),
      "view.zoom_out": () => canvas.zoom(1 / ZOOM_STEP),
      "view.fit": () => canvas.fit(),
      "view.depth": () => this.toggleDepth(),
      "view.help": () => this.state.set({ help: !this.state.help }),
    };
  }

  async toggleDepth() {
    const canvas = this.app.canvas;
    if (!canvas.depth) canvas.depth = await this.app.api.image(`/api/scans/${this.state.scan.id}/depth.png?view=color`);
    this.state.set({ depth: !this.state.depth });
  }
}
