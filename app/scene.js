// The mesh and live tabs: frames of a built-in mesh from the stream. Mesh: the spot noise
// on the surface, one panel per filter mode, orbited by dragging. Live: the mesh turning,
// each frame post-processed through the framebuffer API, as fast as frames come back.

import { busy, fitPixels, HttpError, msText, postForm, setStatus, showError } from "./api.js";

const ORBIT = { azimuth: 30, elevation: 20, distance: 2.8 };

// A canvas that shows the newest frame, fitted to the stage.
class FrameView {
  constructor(canvasId, stageId) {
    this.canvas = document.getElementById(canvasId);
    this.stage = document.getElementById(stageId);
    this.nextId = 1;
    this.shownId = 0;
    this.bitmap = null;
    this.active = false;
    new ResizeObserver(() => { if (this.active) { this.fit(); this.paint(); this.request(); } }).observe(this.stage);
  }

  fit() {
    const dpr = Math.min(2, window.devicePixelRatio || 1);
    this.canvas.width = Math.max(1, Math.round(this.stage.clientWidth * dpr));
    this.canvas.height = Math.max(1, Math.round(this.stage.clientHeight * dpr));
  }

  accept(header, bitmap) {
    if (header.id < this.shownId) { bitmap.close(); return false; }
    this.shownId = header.id;
    if (this.bitmap) this.bitmap.close();
    this.bitmap = bitmap;
    this.header = header;
    this.idle();
    setStatus("status-render", msText(header.render_ms));
    this.canvas.dataset.frameId = String(header.id);
    this.paint();
    return true;
  }

  paint() {
    const ctx = this.canvas.getContext("2d");
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.bitmap) return null;
    const k = Math.min(this.canvas.width / this.bitmap.width, this.canvas.height / this.bitmap.height);
    const w = this.bitmap.width * k, h = this.bitmap.height * k;
    const x = (this.canvas.width - w) / 2, y = (this.canvas.height - h) / 2;
    ctx.imageSmoothingEnabled = true;
    ctx.drawImage(this.bitmap, x, y, w, h);
    return { ctx, x, y, w, h };
  }

  // A frame asked for and not back within BUSY_MS shows the stage's busy sign, if it has one.
  waiting(text) {
    const sign = this.stage.querySelector(".busy");
    if (!sign) return;
    this.idle();
    sign.textContent = text;
    const done = busy(sign);
    this.idle = () => { done(); sign.hidden = true; this.idle = () => {}; };
  }

  idle() {}

  activate() { this.active = true; this.fit(); this.paint(); this.request(); }
  deactivate() { this.active = false; }
  presetChanged() { this.request(); }
}

export class MeshTab extends FrameView {
  constructor({ editor, stream, limits }) {
    super("mesh-canvas", "mesh-stage");
    this.editor = editor;
    this.stream = stream;
    this.maxPixels = limits.max_stream_pixels;
    this.maxUpload = limits.max_upload_bytes;
    this.orbit = { ...ORBIT };
    this.scheduled = false;
    this.uploads = {}; // mesh name ("upload:…") -> what the server said the file holds
    this.bind();
  }

  // A .glb of the user's: checked and kept by the server, then offered as a mesh. A refused
  // file leaves the current mesh and frame as they are.
  async open(file) {
    if (file.size > this.maxUpload) {
      showError(`${file.name}: ${(file.size / 2 ** 20).toFixed(1)} MiB is over this server's limit of ${(this.maxUpload / 2 ** 20).toFixed(0)} MiB`);
      return;
    }
    const form = new FormData();
    form.append("mesh", file, file.name);
    this.waiting("checking the file…");
    let info;
    try {
      info = await (await postForm("/api/mesh", form)).json();
    } catch (err) {
      this.idle();
      showError(err instanceof HttpError ? err.message : `${file.name}: ${err.message}`);
      return;
    }
    this.idle();
    this.uploads[info.mesh] = info;
    const shape = document.getElementById("mesh-shape");
    let option = [...shape.options].find((o) => o.value === info.mesh);
    if (!option) {
      option = new Option(info.name, info.mesh);
      shape.append(option);
    }
    shape.value = info.mesh;
    const camera = document.getElementById("mesh-camera");
    camera.value = info.camera ? "file" : "orbit";
    this.syncControls();
    this.request();
  }

  // The file's camera is offered while an upload with one is shown; grazing needs the plane.
  syncControls() {
    const shape = document.getElementById("mesh-shape");
    const camera = document.getElementById("mesh-camera");
    const info = this.uploads[shape.value];
    const fileCamera = camera.querySelector('option[value="file"]');
    fileCamera.disabled = fileCamera.hidden = !(info && info.camera);
    if (fileCamera.disabled && camera.value === "file") camera.value = "orbit";
    shape.disabled = camera.value === "grazing";
    // The mipmap panel bakes the UVs: not offered with the other mappings.
    const mipmap = document.querySelector('.mesh-filter[value="mipmap"]');
    mipmap.disabled = document.getElementById("mesh-mapping").value !== "uv";
    if (mipmap.disabled) mipmap.checked = false;
    const lights = info ? info.lights.length : 0;
    document.getElementById("mesh-file-info").textContent = info
      ? `${info.name}: ${info.triangles} triangles, ${info.camera ? `its ${info.camera} camera` : "no camera"}, ${lights ? `${lights} light${lights === 1 ? "" : "s"} of its own` : "no lights (the default light)"}.`
      : "";
  }

  filters() {
    return [...document.querySelectorAll(".mesh-filter")].filter((c) => c.checked).map((c) => c.value);
  }

  // While dragging: half resolution now, the full frame once the mouse rests.
  request(interactive = false) {
    if (!this.active) return;
    clearTimeout(this.refine);
    if (interactive) this.refine = setTimeout(() => this.request(false), 300);
    this.scale = interactive ? 0.5 : 1;
    if (this.scheduled) return;
    this.scheduled = true;
    requestAnimationFrame(() => { this.scheduled = false; this.send(this.scale); });
  }

  send(scale) {
    const filters = this.filters();
    const message = document.getElementById("mesh-message");
    message.hidden = filters.length > 0;
    if (!filters.length) {
      this.clear();
      return;
    }
    // Panels in 4:3 (the mesh pass's camera frames a 40° vertical view), as large as fits:
    // side by side, or one above another on a stage taller than wide (a phone held upright;
    // the server still sends them side by side, paint() stacks them).
    const n = filters.length;
    const stacked = this.stacked(n);
    const panelWidth = stacked ? this.canvas.width : this.canvas.width / n;
    const panelHeight = Math.min(stacked ? this.canvas.height / n : this.canvas.height, panelWidth * 0.75);
    const [w, h] = fitPixels(Math.round(panelWidth * n * scale), Math.round(panelHeight * scale), this.maxPixels);
    const view = document.getElementById("mesh-camera").value;
    const grazing = view === "grazing";
    const o = this.orbit;
    // The first mipmap frame of a preset waits for its bake (seconds on a CPU renderer).
    this.waiting(filters.includes("mipmap") ? "rendering (a mipmap bake may take seconds)…" : "rendering…");
    this.stream.send({
      type: "mesh", id: this.nextId++, preset: this.editor.preset,
      mesh: grazing ? "plane" : document.getElementById("mesh-shape").value,
      camera: grazing ? "grazing" : view === "file" ? "file" : [o.azimuth, o.elevation, o.distance],
      filters, shade: document.getElementById("mesh-shade").value, size: [w, h],
      uv_scale: +document.getElementById("mesh-uv").value,
      mapping: document.getElementById("mesh-mapping").value,
    });
  }

  onFrame(header, bitmap) {
    if (!this.accept(header, bitmap)) return;
    Object.assign(this.canvas.dataset, {
      filters: header.filters.join(","), camera: header.camera, frameSize: `${header.width}x${header.height}`,
    });
  }

  // No filter, no frame: the last one would pass for the current settings. Frames still on
  // their way are older than the next request, so accept() drops them.
  clear() {
    clearTimeout(this.refine);
    this.idle();
    this.shownId = this.nextId;
    if (this.bitmap) this.bitmap.close();
    this.bitmap = null;
    this.header = null;
    this.canvas.dataset.filters = "";
    delete this.canvas.dataset.frameId;
    this.paint();
  }

  stacked(panels) { return panels > 1 && this.canvas.height > this.canvas.width; }

  paint() {
    if (!this.bitmap || !this.header) return super.paint();
    const panels = this.header.filters;
    const n = panels.length;
    const stacked = this.stacked(n);
    this.canvas.dataset.layout = stacked ? "rows" : "columns";
    let corners;
    const ctx = this.canvas.getContext("2d");
    if (stacked) {
      // The frame's n panels (each a whole n-th of its width) drawn one above another.
      const bw = this.bitmap.width / n, bh = this.bitmap.height;
      const k = Math.min(this.canvas.width / bw, this.canvas.height / (n * bh));
      const pw = bw * k, ph = bh * k;
      const x = (this.canvas.width - pw) / 2, y = (this.canvas.height - n * ph) / 2;
      ctx.fillStyle = "#000";
      ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
      ctx.imageSmoothingEnabled = true;
      corners = panels.map((_, i) => {
        ctx.drawImage(this.bitmap, i * bw, 0, bw, bh, x, y + i * ph, pw, ph);
        return [x, y + i * ph];
      });
    } else {
      const { x, y, w } = super.paint();
      corners = panels.map((_, i) => [x + (i * w) / n, y]);
    }
    // Label each panel with its filter mode.
    ctx.font = `${Math.round(12 * Math.min(2, window.devicePixelRatio || 1))}px sans-serif`;
    panels.forEach((name, i) => {
      const [px, py] = corners[i];
      ctx.fillStyle = "rgba(0,0,0,0.6)";
      ctx.fillRect(px + 6, py + 6, ctx.measureText(name).width + 12, 20);
      ctx.fillStyle = "#e0a040";
      ctx.fillText(name, px + 12, py + 21);
    });
    return { ctx };
  }

  bind() {
    let drag = null;
    this.canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; this.canvas.setPointerCapture(e.pointerId); });
    this.canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      this.orbit.azimuth -= (e.clientX - drag[0]) * 0.5;
      this.orbit.elevation = Math.max(-85, Math.min(85, this.orbit.elevation + (e.clientY - drag[1]) * 0.5));
      drag = [e.clientX, e.clientY];
      document.getElementById("mesh-camera").value = "orbit";
      this.request(true);
    });
    const end = () => { drag = null; };
    this.canvas.addEventListener("pointerup", end);
    this.canvas.addEventListener("pointercancel", end);
    this.canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.orbit.distance = Math.max(1.2, Math.min(12, this.orbit.distance * Math.exp(e.deltaY * 0.001)));
      this.request(true);
    }, { passive: false });
    // Before the request below: the mipmap panel is dropped first when the mapping leaves uv.
    document.getElementById("mesh-mapping").addEventListener("change", () => this.syncControls());
    for (const el of document.querySelectorAll("#view-mesh select, .mesh-filter")) {
      el.addEventListener("change", () => this.request());
    }
    // The grazing camera looks along the built-in plane: no other mesh to choose then.
    for (const id of ["mesh-camera", "mesh-shape"]) {
      document.getElementById(id).addEventListener("change", () => this.syncControls());
    }
    document.getElementById("mesh-file").addEventListener("change", (e) => {
      const file = e.target.files[0];
      e.target.value = "";
      if (file) this.open(file);
    });
    document.getElementById("mesh-reset").addEventListener("click", () => { this.orbit = { ...ORBIT }; this.request(); });
  }
}

// Adaptive resolution: the live frame is this fraction of the canvas, one of LEVELS, chosen
// so that a frame comes back within TARGET_MS (5 frames/s); the canvas shows it upsampled.
// The server keeps a post-processor per frame size (its tone calibration is measured once),
// so a few fixed levels are reused rather than a new size each frame. The level goes coarser
// when frames take over 1.1x the target and finer when the finer level's predicted time is
// under 0.9x: the band between keeps it from swinging. SETTLE frames must agree before it
// changes (each change restarts the strokes' motion), and the first frame after a change,
// which makes its processor, is not counted. When the mesh stops turning, one frame at the
// full canvas refines the picture.
export const LEVELS = [1, 0.7, 0.5, 0.35, 0.25, 0.18, 0.125];
const TARGET_MS = 200;
const SETTLE = 3;

export function adaptiveStart(level = 2) {
  return { level, smoothed: null, votes: 0, skip: 1, seen: {} };
}

// A frame's time at `level`: an overhead plus a cost per pixel, a + b s², fitted by least
// squares to the times seen at other levels; with one level seen, its time scaled by the
// pixel ratio (an upper bound, since the overhead is scaled too).
function predictedMs(seen, level) {
  const points = Object.entries(seen).map(([l, ms]) => [LEVELS[+l] ** 2, ms]);
  const area = LEVELS[level] ** 2;
  if (points.length === 1) return points[0][1] * area / points[0][0];
  const mean = (f) => points.reduce((sum, p) => sum + f(p), 0) / points.length;
  const mx = mean(([x]) => x), my = mean(([, y]) => y);
  const b = Math.max(0, mean(([x, y]) => (x - mx) * (y - my)) / mean(([x]) => (x - mx) ** 2));
  return Math.max(0, my - b * mx) + b * area;
}

// The adaptive state after a frame of the current level took `ms` (from request to arrival).
export function nextLevel(state, ms) {
  if (state.skip > 0) return { ...state, skip: state.skip - 1 };
  const smoothed = state.smoothed == null ? ms : 0.6 * state.smoothed + 0.4 * ms;
  const seen = { ...state.seen, [state.level]: smoothed };
  let want = 0;
  if (smoothed > 1.1 * TARGET_MS && state.level < LEVELS.length - 1) want = 1;
  else if (state.level > 0 && predictedMs(seen, state.level - 1) < 0.9 * TARGET_MS) want = -1;
  const votes = want === 0 ? 0 : Math.sign(state.votes) === want ? state.votes + want : want;
  if (Math.abs(votes) < SETTLE) return { ...state, smoothed, votes, seen };
  return { level: state.level + want, smoothed: null, votes: 0, skip: 1, seen };
}

export class LiveTab extends FrameView {
  constructor({ editor, stream, limits }) {
    super("live-canvas", "live-stage");
    this.editor = editor;
    this.stream = stream;
    this.maxPixels = limits.max_stream_pixels;
    this.azimuth = 0;
    this.last = 0;
    this.inFlight = false;
    this.adaptive = adaptiveStart();
    for (const id of ["live-play", "live-speed", "live-scale", "live-shape", "live-strokes"]) {
      document.getElementById(id).addEventListener("change", () => this.request());
    }
  }

  moving() {
    return document.getElementById("live-play").checked && +document.getElementById("live-speed").value > 0;
  }

  // The fraction of the canvas to render now, and whether the adaptive level chose it.
  scale() {
    const choice = document.getElementById("live-scale").value;
    if (choice !== "auto") return { scale: +choice, adapting: false };
    return this.moving() ? { scale: LEVELS[this.adaptive.level], adapting: true } : { scale: 1, adapting: false };
  }

  // One frame in flight: the next is asked for when one arrives, so the rate is whatever
  // the renderer sustains and nothing queues.
  request() {
    const now = performance.now();
    // A frame lost with a dropped connection must not stop the loop for good.
    if (!this.active || (this.inFlight && now - this.sentAt < 15000)) return;
    this.sentAt = now;
    if (this.moving() && this.last) {
      this.azimuth = (this.azimuth + (+document.getElementById("live-speed").value) * Math.min(0.5, (now - this.last) / 1000)) % 360;
    }
    this.last = now;
    const { scale, adapting } = this.scale();
    this.sent = { scale, adapting };
    const [w, h] = fitPixels(Math.max(16, Math.round(this.canvas.width * scale)),
      Math.max(16, Math.round(this.canvas.height * scale)), this.maxPixels);
    this.inFlight = true;
    this.stream.send({
      type: "live", id: this.nextId++, preset: this.editor.preset,
      mesh: document.getElementById("live-shape").value, azimuth: this.azimuth, size: [w, h],
      strokes: document.getElementById("live-strokes").value, quality: 80,
    });
  }

  onFrame(header, bitmap) {
    this.inFlight = false;
    const ms = performance.now() - this.sentAt;
    if (this.accept(header, bitmap)) {
      const { scale, adapting } = this.sent;
      Object.assign(this.canvas.dataset, { strokes: header.strokes, scale: String(scale), size: `${header.width}x${header.height}` });
      const how = adapting ? "adaptive" : document.getElementById("live-scale").value === "auto" ? "still, full" : "fixed";
      setStatus("live-resolution", `${header.width}×${header.height} (${Math.round(scale * 100)} %, ${how})`);
      if (adapting) this.adaptive = nextLevel(this.adaptive, ms);
    }
    // Turning: the next frame. Stopped while an adaptive frame was on its way: the refined one.
    if (this.active && (this.moving() || this.sent.adapting)) this.request();
  }

  onError() { this.inFlight = false; }

  // Another canvas size: other times per level.
  fit() { super.fit(); this.adaptive = adaptiveStart(this.adaptive ? this.adaptive.level : 2); }

  presetChanged() {
    // Another preset costs another time: adapt again, from where the level is.
    this.adaptive = adaptiveStart(this.adaptive.level);
    if (!this.inFlight) this.request();
  }

  deactivate() { super.deactivate(); this.last = 0; }
}
