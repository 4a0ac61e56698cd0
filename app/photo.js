// The photo tab: a photograph in, the stylized picture out, before/after with a split.
// Previews go to POST /api/stylize with a copy of the photo at most PREVIEW_SIDE wide, one
// request in flight per tab (a change made meanwhile is sent when it returns) and the header
// X-Stylize-Preview, so the server also keeps only this tab's newest. Downloads send the
// original file and get the full-size result.

import { busy, clientId, download, HttpError, postForm, setStatus, showError, openFilesFrom } from "./api.js";
import { arrowSteps } from "./sliders.js";

// Preview size: the first preview of a photo is FIRST_SIDE pixels long, later ones as long as
// lets one render take about PREVIEW_MS (from the measured cost per pixel), within
// [MIN_SIDE, MAX_SIDE]. Photo presets keep their look at any size (frequency counts cells per
// image height), so a small preview shows the same strokes, only softer.
const FIRST_SIDE = 320, MIN_SIDE = 256, MAX_SIDE = 1024, PREVIEW_MS = 1500;
// Formats the server reads and browsers do not show: a file the browser cannot decode is
// sent to the server only when it has one of these names.
const SERVER_ONLY = /\.(exr|hdr|tiff?)$/i;

async function decode(file) {
  try {
    return await createImageBitmap(file);
  } catch (_) {
    return null; // EXR, TIFF, HDR: the browser cannot show them; the server still can
  }
}

async function scaled(bitmap, side) {
  const k = side / Math.max(bitmap.width, bitmap.height);
  const canvas = document.createElement("canvas");
  canvas.width = Math.max(1, Math.round(bitmap.width * k));
  canvas.height = Math.max(1, Math.round(bitmap.height * k));
  const ctx = canvas.getContext("2d");
  ctx.imageSmoothingQuality = "high";
  ctx.drawImage(bitmap, 0, 0, canvas.width, canvas.height);
  return new Promise((resolve) => canvas.toBlob(resolve, "image/png"));
}

export class PhotoTab {
  constructor({ editor, samples, limits }) {
    this.editor = editor;
    this.samples = samples;
    this.limits = limits;
    this.canvas = document.getElementById("photo-canvas");
    this.stage = document.getElementById("photo-stage");
    this.split = document.getElementById("photo-split");
    this.busy = document.getElementById("photo-busy");
    // The photo on show, {file, name, before: ImageBitmap|null, previews: {side: Blob}, side},
    // and one just opened: it replaces the one on show only once the server has stylized it,
    // so a file that turns out bad costs an error message, not the work on screen.
    this.photo = null;
    this.pending = null;
    this.after = null;
    this.control = null;
    this.inFlight = false;
    this.dirty = false;
    this.active = false;
    this.bind();
    this.buildSamples();
  }

  buildSamples() {
    const box = document.getElementById("samples");
    for (const sample of this.samples) {
      const button = document.createElement("button");
      button.title = `${sample.name}: ${sample.credit}`;
      button.dataset.sample = sample.name;
      const img = document.createElement("img");
      img.src = sample.url;
      img.alt = sample.name;
      button.append(img);
      button.addEventListener("click", () => this.openSample(sample));
      box.append(button);
    }
  }

  async openSample(sample) {
    try {
      const response = await fetch(sample.url);
      if (!response.ok) throw new Error(`${response.status}`);
      const blob = await response.blob();
      await this.open(new File([blob], sample.url.split("/").pop(), { type: blob.type }));
    } catch (err) {
      showError(`sample ${sample.name}: ${err.message}`);
    }
  }

  async open(file) {
    if (file.size > this.limits.max_upload_bytes) {
      showError(`${file.name}: ${(file.size / 2 ** 20).toFixed(1)} MiB is over this server's limit of ${(this.limits.max_upload_bytes / 2 ** 20).toFixed(0)} MiB`);
      return;
    }
    const bitmap = await decode(file);
    if (!bitmap && !SERVER_ONLY.test(file.name)) {
      showError(`${file.name}: not a picture this browser can read${this.keeping()}`);
      return;
    }
    this.dropPending();
    this.pending = { file, name: file.name.replace(/\.[^.]*$/, ""), before: bitmap, previews: {}, side: FIRST_SIDE };
    this.refresh();
  }

  keeping() {
    return this.photo ? `; still showing ${this.photo.file.name}` : "";
  }

  dropPending() {
    if (this.pending && this.pending.before) this.pending.before.close();
    this.pending = null;
  }

  // The opened photo's first result arrived: it becomes the photo on show.
  promote(photo) {
    if (this.photo && this.photo.before) this.photo.before.close();
    this.photo = photo;
    this.pending = null;
    document.getElementById("drop-hint").hidden = true;
    const bitmap = photo.before;
    document.getElementById("photo-info").textContent = bitmap ? `${photo.file.name} ${bitmap.width}×${bitmap.height}` : photo.file.name;
  }

  params() {
    const doc = this.editor.doc;
    // {"preset": NAME, ...overrides}: the whole edited preset as overrides of its bundled base.
    const params = doc.base ? { preset: doc.base, ...doc.preset } : { preset: doc.preset };
    const mapping = document.getElementById("mapping").value.trim();
    if (this.control && mapping) params.mapping = mapping;
    return params;
  }

  form(photo, image, extra = {}) {
    const form = new FormData();
    form.append("image", image, photo.file.name);
    form.append("params", JSON.stringify(this.params()));
    if (this.control && document.getElementById("mapping").value.trim()) form.append("control", this.control, this.control.name);
    for (const [key, value] of Object.entries(extra)) form.append(key, value);
    return form;
  }

  async refresh() {
    const photo = this.pending || this.photo;
    if (!photo || !this.active) return;
    if (this.inFlight) { this.dirty = true; return; }
    this.inFlight = true;
    this.dirty = false;
    const done = busy(this.busy);
    try {
      const [image, pixels] = await this.previewImage(photo);
      this.canvas.dataset.sentFor = photo.file.name; // for people and tests, as resultFor
      const response = await postForm("/api/stylize", this.form(photo, image), { "X-Stylize-Preview": clientId });
      const bitmap = await createImageBitmap(await response.blob());
      if (photo !== (this.pending || this.photo)) { bitmap.close(); return; } // another photo was opened meanwhile
      if (photo === this.pending) this.promote(photo);
      if (this.after) this.after.close();
      this.after = bitmap;
      const ms = +response.headers.get("X-Render-Ms") || 0;
      setStatus("status-render", `${ms.toFixed(0)} ms`);
      this.adapt(photo, ms, pixels);
      // For people and tests: how many results were shown, and of which file.
      this.canvas.dataset.results = String(+(this.canvas.dataset.results || 0) + 1);
      this.canvas.dataset.resultFor = photo.file.name;
      this.paint();
    } catch (err) {
      if (err instanceof HttpError && err.status === 409) return; // superseded: dirty re-sends
      if (photo === this.pending) {
        // The file just opened is no good: forget it, never send it again, keep what was on show.
        this.dropPending();
        showError(`${photo.file.name}: ${err.message}${this.keeping()}`);
      } else showError(`stylize: ${err.message}`);
    } finally {
      this.inFlight = false;
      done();
      this.busy.hidden = true;
      if (this.dirty) this.refresh();
    }
  }

  // The photo at the current preview side (cached per side), and its pixel count.
  async previewImage(photo) {
    const before = photo.before;
    if (!before) return [photo.file, 0]; // not decodable here: the server gets the file
    const longest = Math.max(before.width, before.height);
    const side = Math.min(photo.side, longest);
    if (!photo.previews[side]) {
      photo.previews[side] = side === longest ? photo.file : await scaled(before, side);
    }
    const k = side / longest;
    return [photo.previews[side], Math.round(before.width * k) * Math.round(before.height * k)];
  }

  // Pick the next preview side from this one's cost; refine once when it is worth it.
  adapt(photo, ms, pixels) {
    if (!pixels || !ms || !photo.before) return;
    const before = photo.before;
    const aspect = Math.min(before.width, before.height) / Math.max(before.width, before.height);
    const affordable = Math.sqrt((PREVIEW_MS / (ms / pixels)) / aspect);
    const side = Math.round(Math.min(MAX_SIDE, Math.max(MIN_SIDE, affordable)) / 32) * 32;
    const grow = side > photo.side * 1.25;
    photo.side = side;
    if (grow) this.dirty = true;
  }

  paint() {
    const dpr = Math.min(2, window.devicePixelRatio || 1);
    const W = Math.max(1, Math.round(this.stage.clientWidth * dpr));
    const H = Math.max(1, Math.round(this.stage.clientHeight * dpr));
    if (this.canvas.width !== W || this.canvas.height !== H) { this.canvas.width = W; this.canvas.height = H; }
    const ctx = this.canvas.getContext("2d");
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, W, H);
    const source = this.photo && (this.photo.before || this.after);
    if (!source) return;
    const k = Math.min(W / source.width, H / source.height);
    const w = source.width * k, h = source.height * k, x = (W - w) / 2, y = (H - h) / 2;
    const splitX = x + w * +this.split.value;
    if (this.after) ctx.drawImage(this.after, x, y, w, h);
    if (this.photo.before) {
      ctx.save();
      ctx.beginPath();
      ctx.rect(x, y, splitX - x, h);
      ctx.clip();
      ctx.drawImage(this.photo.before, x, y, w, h);
      ctx.restore();
    }
    ctx.fillStyle = "#e0a040";
    ctx.fillRect(splitX - dpr, y, 2 * dpr, h);
  }

  async save(format) {
    if (!this.photo) { showError("open a photo first"); return; }
    const done = busy(this.busy);
    try {
      const response = await postForm("/api/stylize", this.form(this.photo, this.photo.file, { format }));
      const preset = (this.editor.preset.name || "stylized").replace(/[^\w-]+/g, "_");
      download(await response.blob(), `${this.photo.name}-${preset}.${format}`);
    } catch (err) {
      showError(`download: ${err.message}`);
    } finally {
      done();
      this.busy.hidden = true;
    }
  }

  activate() {
    this.active = true;
    this.paint();
    if (!this.photo && !this.pending && this.samples.length) this.openSample(this.samples[0]);
    else this.refresh();
  }

  deactivate() { this.active = false; }

  presetChanged() { this.refresh(); }

  bind() {
    new ResizeObserver(() => { if (this.active) this.paint(); }).observe(this.stage);
    this.split.addEventListener("input", () => this.paint());
    arrowSteps(this.split);
    let dragging = false;
    const setSplit = (e) => {
      const rect = this.canvas.getBoundingClientRect();
      this.split.value = String(Math.min(1, Math.max(0, (e.clientX - rect.left) / rect.width)));
      this.paint();
    };
    this.canvas.addEventListener("pointerdown", (e) => { dragging = true; this.canvas.setPointerCapture(e.pointerId); setSplit(e); });
    this.canvas.addEventListener("pointermove", (e) => { if (dragging) setSplit(e); });
    this.canvas.addEventListener("pointerup", () => { dragging = false; });
    openFilesFrom(document.getElementById("photo-file"), this.stage, (file) => this.open(file));
    document.getElementById("photo-png").addEventListener("click", () => this.save("png"));
    document.getElementById("photo-exr").addEventListener("click", () => this.save("exr"));
    document.getElementById("control-file").addEventListener("change", (e) => {
      this.control = e.target.files[0] || null;
      e.target.value = "";
      document.getElementById("control-name").textContent = this.control ? this.control.name : "";
      this.refresh();
    });
    document.getElementById("mapping").addEventListener("change", () => this.refresh());
    document.getElementById("control-clear").addEventListener("click", () => {
      this.control = null;
      document.getElementById("control-name").textContent = "";
      this.refresh();
    });
  }
}
