// Live events over /api/ws, reconnecting with backoff; listeners get the parsed event objects.

export class LiveEvents extends EventTarget {
  constructor(url) {
    super();
    this.url = url;
    this.connected = false;
    this._delay = 500;
    this._closed = false;
    this._connect();
  }

  _connect() {
    if (this._closed) return;
    const ws = new WebSocket(this.url);
    this._ws = ws;
    ws.addEventListener("open", () => {
      this._delay = 500;
      this._status(true);
    });
    ws.addEventListener("message", (msg) => {
      let event;
      try {
        event = JSON.parse(msg.data);
      } catch {
        return;
      }
      if (event && typeof event.type === "string") this.dispatchEvent(new CustomEvent("event", { detail: event }));
    });
    ws.addEventListener("close", () => {
      this._status(false);
      setTimeout(() => this._connect(), this._delay);
      this._delay = Math.min(10000, this._delay * 2);
    });
  }

  _status(connected) {
    if (this.connected === connected) return;
    this.connected = connected;
    this.dispatchEvent(new CustomEvent("status", { detail: connected }));
  }

  close() {
    this._closed = true;
    this._ws?.close();
  }
}
