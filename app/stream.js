// The live stream client: one WebSocket to /ws, JSON requests out, binary frames in
// (stylize/server/stream.py documents the format), reconnecting by itself.

import { setStatus } from "./api.js";

export class Stream {
  constructor({ onFrame, onError }) {
    this.onFrame = onFrame;
    this.onError = onError;
    this.socket = null;
    this.waiting = null; // the newest request made while disconnected
    this.retry = 250;
    this.arrivals = [];
    this.frames = 0;
    this.connect();
    setInterval(() => this.showFps(), 1000);
  }

  connect() {
    const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`;
    const socket = new WebSocket(url);
    socket.binaryType = "arraybuffer";
    this.socket = socket;
    setStatus("status-conn", "connecting", "");
    socket.addEventListener("open", () => {
      this.retry = 250;
      setStatus("status-conn", "live", "ok");
      if (this.waiting) { socket.send(JSON.stringify(this.waiting)); this.waiting = null; }
    });
    socket.addEventListener("message", (event) => this.receive(event.data));
    socket.addEventListener("close", () => {
      setStatus("status-conn", "reconnecting", "bad");
      this.socket = null;
      setTimeout(() => this.connect(), this.retry);
      this.retry = Math.min(5000, this.retry * 2);
    });
  }

  get open() {
    return this.socket && this.socket.readyState === WebSocket.OPEN;
  }

  send(message) {
    if (this.open) this.socket.send(JSON.stringify(message));
    else this.waiting = message;
  }

  async receive(data) {
    if (typeof data === "string") {
      const message = JSON.parse(data);
      if (message.type === "error") this.onError(message);
      return;
    }
    const view = new DataView(data);
    const length = view.getUint32(0, false);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(data, 4, length)));
    const blob = new Blob([new Uint8Array(data, 4 + length)], { type: "image/jpeg" });
    const bitmap = await createImageBitmap(blob);
    this.countFrame();
    this.onFrame(header, bitmap);
  }

  countFrame() {
    this.frames += 1;
    this.arrivals.push(performance.now());
    document.body.dataset.frames = String(this.frames);
    this.showFps();
  }

  // Frames per second over the last two seconds of arrivals; a dash when frames are not
  // streaming (one frame per edit is not a rate: "0.0 fps" would read as something stuck).
  showFps() {
    const now = performance.now();
    while (this.arrivals.length && now - this.arrivals[0] > 2000) this.arrivals.shift();
    const n = this.arrivals.length;
    const span = n > 1 ? (this.arrivals[n - 1] - this.arrivals[0]) / 1000 : 0;
    setStatus("status-fps", span > 0 ? `${((n - 1) / span).toFixed(1)} fps` : "– fps");
  }
}
