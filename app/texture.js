// The texture tab: the edited preset rendered live over a uv window, through the stream.
// Pan and zoom move the window (so the analytic filter's work shows when zoomed out); the last
// frame is redrawn at once where the new window puts it, and a fresh one replaces it.

import { busy, download, fitPixels, msText, postJSON, readout, setStatus, showError } from "./api.js";

// While dragging or animating, frames are rendered at a lower resolution chosen so that one
// takes about INTERACTIVE_MS (from the measured cost per pixel), between 1/5 and full size.
const INTERACTIVE_MS = 80;
const MIN_SCALE = 0.2;
const REFINE_AFTER_MS = 250;
const MIN_SPAN = 1e-3, MAX_SPAN = 1e4;
const DRIFT = [0.11, 0.07]; // animate: the window drifts by this many widths per second

export class TextureTab {
  constructor({ editor, stream, limits }) {
    this.editor = editor;
    this.stream = stream;
    this.maxPixels = limits.max_stream_pixels;
    this.canvas = document.getElementById("tex-canvas");
    this.overlay = document.getElementById("tex-overlay");
    this.stage = document.getElementById("tex-stage");
    this.filter = document.getElementById("tex-filter");
    this.viewSelect = document.getElementById("tex-view");
    this.grid = document.getElementById("tex-grid");
    this.animate = document.getElementById("tex-animate");
    this.view = { cu: 0.5, cv: 0.5, span: 1 };
    this.nextId = 1;
    this.shownId = 0;
    this.frame = null;
    this.active = false;
    this.pendingScale = null;
    this.refineTimer = null;
    this.lastFrameTime = 0;
    this.msPerPixel = null;
    this.lastPresetChange = 0;
    this.bind();
  }

  // -- view window ------------------------------------------------------------------
  resetView() {
    const uv = this.editor.preset.uv || [0, 0, 1, 1];
    const [w, h] = [this.canvas.width || 1, this.canvas.height || 1];
    this.view = {
      cu: (uv[0] + uv[2]) / 2,
      cv: (uv[1] + uv[3]) / 2,
      span: Math.max(Math.abs(uv[2] - uv[0]), Math.abs(uv[3] - uv[1]) * w / h),
    };
  }

  uvWindow() {
    const { cu, cv, span } = this.view;
    const spanV = span * this.canvas.height / Math.max(1, this.canvas.width);
    return [cu - span / 2, cv - spanV / 2, cu + span / 2, cv + spanV / 2];
  }

  zoom(factor, px, py) {
    const [u0, v0, u1, v1] = this.uvWindow();
    const u = u0 + (px / this.canvas.width) * (u1 - u0);
    const v = v0 + (py / this.canvas.height) * (v1 - v0);
    const span = Math.min(MAX_SPAN, Math.max(MIN_SPAN, this.view.span * factor));
    const k = span / this.view.span;
    // Keep the uv under the cursor where it is.
    this.view = { cu: u + (this.view.cu - u) * k, cv: v + (this.view.cv - v) * k, span };
    this.changed(true);
  }

  // -- requests ---------------------------------------------------------------------
  interactiveScale() {
    if (!this.msPerPixel) return 0.5;
    const pixels = this.canvas.width * this.canvas.height;
    return Math.min(1, Math.max(MIN_SCALE, Math.sqrt(INTERACTIVE_MS / (this.msPerPixel * pixels))));
  }

  changed(interactive) {
    this.paint();
    this.request(interactive ? this.interactiveScale() : 1);
    clearTimeout(this.refineTimer);
    if (interactive) this.refineTimer = setTimeout(() => this.request(1), REFINE_AFTER_MS);
  }

  // Coalesce to one request per animation frame, the newest; the server keeps only the
  // newest anyway.
  request(scale) {
    if (!this.active) return;
    this.pendingScale = scale;
    if (this.scheduled) return;
    this.scheduled = true;
    requestAnimationFrame(() => {
      this.scheduled = false;
      const s = this.pendingScale;
      this.pendingScale = null;
      this.send(s);
    });
  }

  frameSize(scale) {
    return fitPixels(Math.max(8, Math.round(this.canvas.width * scale)),
      Math.max(8, Math.round(this.canvas.height * scale)), this.maxPixels);
  }

  // The frame on screen is the full-resolution render of the current window and settings.
  frameIsCurrent() {
    const f = this.frame;
    if (!f) return false;
    const [w, h] = this.frameSize(1);
    const filter = this.filter.checked ? "analytic" : "none";
    return f.uv.join(",") === this.uvWindow().join(",") && f.size === `${w}x${h}`
      && f.filter === filter && f.view === this.viewSelect.value && f.id >= this.lastPresetChange;
  }

  send(scale) {
    const [w, h] = this.frameSize(scale);
    this.stream.send({
      type: "texture", id: this.nextId++, preset: this.editor.preset, size: [w, h],
      uv: this.uvWindow(), filter: this.filter.checked ? "analytic" : "none",
      view: this.viewSelect.value, quality: scale < 1 ? 70 : 88,
    });
  }

  onFrame(header, bitmap) {
    if (header.id < this.shownId) { bitmap.close(); return; } // an older frame, late
    this.shownId = header.id;
    if (this.frame) this.frame.bitmap.close();
    this.frame = { bitmap, uv: header.uv, id: header.id, size: `${header.width}x${header.height}`,
      filter: header.filter, view: header.view };
    setStatus("status-render", msText(header.render_ms));
    const cost = header.render_ms / (header.width * header.height);
    this.msPerPixel = this.msPerPixel ? 0.5 * (this.msPerPixel + cost) : cost;
    // For people and tests: what the frame on screen is.
    Object.assign(this.canvas.dataset, {
      frameId: String(header.id), frameUv: header.uv.join(","),
      frameSize: `${header.width}x${header.height}`, frameFilter: header.filter,
    });
    this.paint();
    if (this.animate.checked && this.active) this.drift();
  }

  drift() {
    const now = performance.now();
    const dt = Math.min(0.25, (now - (this.lastFrameTime || now)) / 1000);
    this.lastFrameTime = now;
    this.view.cu += DRIFT[0] * this.view.span * dt;
    this.view.cv += DRIFT[1] * this.view.span * dt;
    this.send(this.interactiveScale());
  }

  // -- drawing ----------------------------------------------------------------------
  paint() {
    const ctx = this.canvas.getContext("2d");
    const { width: W, height: H } = this.canvas;
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, W, H);
    const [u0, v0, u1, v1] = this.uvWindow();
    const toX = (u) => ((u - u0) / (u1 - u0)) * W;
    const toY = (v) => ((v - v0) / (v1 - v0)) * H;
    if (this.frame) {
      const [fu0, fv0, fu1, fv1] = this.frame.uv;
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(this.frame.bitmap, toX(fu0), toY(fv0), toX(fu1) - toX(fu0), toY(fv1) - toY(fv0));
    }
    document.getElementById("tex-uv").textContent =
      `uv ${readout(u0)}, ${readout(v0)} → ${readout(u1)}, ${readout(v1)}`;
    this.paintGrid(u0, v0, u1, v1, toX, toY);
    this.canvas.dataset.frameCurrent = String(this.frameIsCurrent());
  }

  // The uv unit tiles: where the texture would repeat if it were a tiled bitmap (it is not:
  // spot noise has no period, which the tile borders make visible).
  paintGrid(u0, v0, u1, v1, toX, toY) {
    const ctx = this.overlay.getContext("2d");
    ctx.clearRect(0, 0, this.overlay.width, this.overlay.height);
    if (!this.grid.checked || u1 - u0 > 200) return;
    ctx.strokeStyle = "rgba(224,160,64,0.7)";
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let u = Math.ceil(u0); u <= u1; u++) { ctx.moveTo(toX(u), 0); ctx.lineTo(toX(u), this.overlay.height); }
    for (let v = Math.ceil(v0); v <= v1; v++) { ctx.moveTo(0, toY(v)); ctx.lineTo(this.overlay.width, toY(v)); }
    ctx.stroke();
  }

  resize() {
    const dpr = Math.min(2, window.devicePixelRatio || 1);
    const w = Math.max(1, Math.round(this.stage.clientWidth * dpr));
    const h = Math.max(1, Math.round(this.stage.clientHeight * dpr));
    if (w === this.canvas.width && h === this.canvas.height) return;
    const oldWidth = this.canvas.width || w;
    for (const c of [this.canvas, this.overlay]) { c.width = w; c.height = h; }
    if (!this.sized) { this.sized = true; this.resetView(); } else this.view.span *= w / oldWidth;
    this.changed(true);
  }

  // -- wiring -----------------------------------------------------------------------
  // A quick half-resolution frame first, so a result shows at once, then the full one.
  activate() {
    this.active = true;
    this.resize();
    this.changed(true);
  }

  deactivate() {
    this.active = false;
    this.animate.checked = false;
  }

  presetChanged(final) {
    this.lastPresetChange = this.nextId; // frames requested before this show the old preset
    if (this.active) this.changed(!final);
  }

  position(e) {
    const rect = this.canvas.getBoundingClientRect();
    return [(e.clientX - rect.left) * this.canvas.width / rect.width, (e.clientY - rect.top) * this.canvas.height / rect.height];
  }

  bind() {
    new ResizeObserver(() => { if (this.active) this.resize(); }).observe(this.stage);
    let drag = null;
    this.canvas.addEventListener("pointerdown", (e) => {
      drag = this.position(e);
      this.canvas.setPointerCapture(e.pointerId);
    });
    this.canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const [x, y] = this.position(e);
      const [u0, v0, u1, v1] = this.uvWindow();
      this.view.cu -= ((x - drag[0]) / this.canvas.width) * (u1 - u0);
      this.view.cv -= ((y - drag[1]) / this.canvas.height) * (v1 - v0);
      drag = [x, y];
      this.changed(true);
    });
    const end = () => { drag = null; };
    this.canvas.addEventListener("pointerup", end);
    this.canvas.addEventListener("pointercancel", end);
    this.canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      const [x, y] = this.position(e);
      this.zoom(Math.exp(e.deltaY * 0.0015), x, y);
    }, { passive: false });
    this.canvas.addEventListener("dblclick", () => { this.resetView(); this.changed(false); });
    const center = () => [this.canvas.width / 2, this.canvas.height / 2];
    document.getElementById("tex-zoom-in").addEventListener("click", () => this.zoom(1 / 1.5, ...center()));
    document.getElementById("tex-zoom-out").addEventListener("click", () => this.zoom(1.5, ...center()));
    document.getElementById("tex-reset").addEventListener("click", () => { this.resetView(); this.changed(false); });
    for (const el of [this.filter, this.viewSelect]) el.addEventListener("change", () => this.changed(false));
    this.grid.addEventListener("change", () => this.paint());
    this.animate.addEventListener("change", () => {
      this.lastFrameTime = 0;
      if (this.animate.checked) this.drift(); else this.request(1);
    });
    document.getElementById("tex-png").addEventListener("click", () => this.save("png"));
    document.getElementById("tex-exr").addEventListener("click", () => this.save("exr"));
  }

  async save(format) {
    // The size menu names the long side; the other follows the preview's shape.
    const side = +document.getElementById("tex-size").value;
    const wide = this.canvas.width >= this.canvas.height;
    const ratio = wide ? this.canvas.height / this.canvas.width : this.canvas.width / this.canvas.height;
    const other = Math.max(1, Math.round(side * ratio));
    const [width, height] = wide ? [side, other] : [other, side];
    const button = document.getElementById(`tex-${format}`);
    const done = busy(button);
    button.disabled = true;
    try {
      const response = await postJSON("/api/texture", {
        preset: this.editor.preset, size: [width, height], uv: this.uvWindow(),
        filter: this.filter.checked ? "analytic" : "none", view: this.viewSelect.value, format,
      });
      const name = (this.editor.preset.name || "texture").replace(/[^\w-]+/g, "_");
      download(await response.blob(), `${name}.${format}`);
    } catch (err) {
      showError(`download: ${err.message}`);
    } finally {
      done();
      button.disabled = false;
    }
  }
}
