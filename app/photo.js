// The photo tab: a photograph in, the stylized picture out, before/after with a split.
// Previews go to POST /api/stylize with a copy of the photo at most PREVIEW_SIDE wide, one
// request in flight per tab (a change made meanwhile is sent when it returns) and the header
// X-Stylize-Preview, so the server also keeps only this tab's newest. Downloads send the
// original file and get the full-size result.

import { clientId, download, HttpError, postForm, setStatus, showError } from "./api.js";

// Preview size: the first preview of a photo is FIRST_SIDE pixels long, later ones as long as
// lets one render take about PREVIEW_MS (from the measured cost per pixel), within
// [MIN_SIDE, MAX_SIDE]. Photo presets keep their look at any size (frequency counts cells per
// image height), so a small preview shows the same strokes, only softer.
const FIRST_SIDE = 320, MIN_SIDE = 256, MAX_SIDE = 1024, PREVIEW_MS = 1500;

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
    this.photo = null; // {file, name, before: ImageBitmap|null, previews: {side: Blob}}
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
    if (this.photo && this.photo.before) this.photo.before.close();
    this.photo = { file, name: file.name.replace(/\.[^.]*$/, ""), before: bitmap, previews: {} };
    this.side = FIRST_SIDE;
    this.after = null;
    document.getElementById("drop-hint").hidden = true;
    document.getElementById("photo-info").textContent = bitmap ? `${file.name} ${bitmap.width}×${bitmap.height}` : file.name;
    this.paint();
    this.refresh();
  }

  params() {
    const doc = this.editor.doc;
    // {"preset": NAME, ...overrides}: the whole edited preset as overrides of its bundled base.
    const params = doc.base ? { preset: doc.base, ...doc.preset } : { preset: doc.preset };
    const mapping = document.getElementById("mapping").value.trim();
    if (this.control && mapping) params.mapping = mapping;
    return params;
  }

  form(image, extra = {}) {
    const form = new FormData();
    form.append("image", image, this.photo.file.name);
    form.append("params", JSON.stringify(this.params()));
    if (this.control && document.getElementById("mapping").value.trim()) form.append("control", this.control, this.control.name);
    for (const [key, value] of Object.entries(extra)) form.append(key, value);
    return form;
  }

  async refresh() {
    if (!this.photo || !this.active) return;
    if (this.inFlight) { this.dirty = true; return; }
    this.inFlight = true;
    this.dirty = false;
    this.busy.hidden = false;
    const photo = this.photo;
    try {
      const [image, pixels] = await this.previewImage();
      const response = await postForm("/api/stylize", this.form(image), { "X-Stylize-Preview": clientId });
      const bitmap = await createImageBitmap(await response.blob());
      if (photo !== this.photo) { bitmap.close(); return; } // another photo was opened meanwhile
      if (this.after) this.after.close();
      this.after = bitmap;
      const ms = +response.headers.get("X-Render-Ms") || 0;
      setStatus("status-render", `${ms.toFixed(0)} ms`);
      this.adapt(ms, pixels);
      // For people and tests: how many results were shown, and of which file.
      this.canvas.dataset.results = String(+(this.canvas.dataset.results || 0) + 1);
      this.canvas.dataset.resultFor = photo.file.name;
      this.paint();
    } catch (err) {
      if (!(err instanceof HttpError && err.status === 409)) showError(`stylize: ${err.message}`);
    } finally {
      this.inFlight = false;
      this.busy.hidden = true;
      if (this.dirty) this.refresh();
    }
  }

  // The photo at the current preview side (cached per side), and its pixel count.
  async previewImage() {
    const before = this.photo.before;
    if (!before) return [this.photo.file, 0]; // not decodable here: the server gets the file
    const longest = Math.max(before.width, before.height);
    const side = Math.min(this.side, longest);
    if (!this.photo.previews[side]) {
      this.photo.previews[side] = side === longest ? this.photo.file : await scaled(before, side);
    }
    const k = side / longest;
    return [this.photo.previews[side], Math.round(before.width * k) * Math.round(before.height * k)];
  }

  // Pick the next preview side from this one's cost; refine once when it is worth it.
  adapt(ms, pixels) {
    if (!pixels || !ms || !this.photo.before) return;
    const before = this.photo.before;
    const aspect = Math.min(before.width, before.height) / Math.max(before.width, before.height);
    const affordable = Math.sqrt((PREVIEW_MS / (ms / pixels)) / aspect);
    const side = Math.round(Math.min(MAX_SIDE, Math.max(MIN_SIDE, affordable)) / 32) * 32;
    const grow = side > this.side * 1.25;
    this.side = side;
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
    this.busy.hidden = false;
    try {
      const response = await postForm("/api/stylize", this.form(this.photo.file, { format }));
      const preset = (this.editor.preset.name || "stylized").replace(/[^\w-]+/g, "_");
      download(await response.blob(), `${this.photo.name}-${preset}.${format}`);
    } catch (err) {
      showError(`download: ${err.message}`);
    } finally {
      this.busy.hidden = true;
    }
  }

  activate() {
    this.active = true;
    this.paint();
    if (!this.photo && this.samples.length) this.openSample(this.samples[0]);
    else this.refresh();
  }

  deactivate() { this.active = false; }

  presetChanged() { this.refresh(); }

  bind() {
    new ResizeObserver(() => { if (this.active) this.paint(); }).observe(this.stage);
    this.split.addEventListener("input", () => this.paint());
    let dragging = false;
    const setSplit = (e) => {
      const rect = this.canvas.getBoundingClientRect();
      this.split.value = String(Math.min(1, Math.max(0, (e.clientX - rect.left) / rect.width)));
      this.paint();
    };
    this.canvas.addEventListener("pointerdown", (e) => { dragging = true; this.canvas.setPointerCapture(e.pointerId); setSplit(e); });
    this.canvas.addEventListener("pointermove", (e) => { if (dragging) setSplit(e); });
    this.canvas.addEventListener("pointerup", () => { dragging = false; });
    document.getElementById("photo-file").addEventListener("change", (e) => {
      const file = e.target.files[0];
      e.target.value = "";
      if (file) this.open(file).catch((err) => showError(err.message));
    });
    this.stage.addEventListener("dragover", (e) => { e.preventDefault(); this.stage.classList.add("dragging"); });
    this.stage.addEventListener("dragleave", () => this.stage.classList.remove("dragging"));
    this.stage.addEventListener("drop", (e) => {
      e.preventDefault();
      this.stage.classList.remove("dragging");
      const file = e.dataTransfer.files[0];
      if (file) this.open(file).catch((err) => showError(err.message));
    });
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
