// The video tab: a short clip in, a few of its frames stylized two ways side by side (the
// strokes following what moves, `--flow auto`, and fixed to the screen, `--flow none`), then
// the whole clip rendered on the server as a job with progress, cancellable, and its MP4 to
// download. The clip is uploaded once (POST /api/video: the server checks it and keeps it by
// its digest); previews and renders name it. A file the server refuses leaves the clip and
// the preview on show as they were.

import { busy, clientId, HttpError, msText, postForm, postJSON, getJSON, setStatus, showError, openFilesFrom } from "./api.js";

// Preview: FRAMES consecutive frames (motion shows between neighbours) at a long side of
// PREVIEW_SIDE, and the job's progress asked for every POLL_MS (the server cancels a job
// nobody asks about for a minute: a closed page leaves no render running).
const FRAMES = 4, PREVIEW_SIDE = 320, POLL_MS = 400, PLAY_MS = 250;
const NARROW_STAGE = 600; // CSS pixels
const LABELS = { source: "source", auto: "coherent (flow auto)", none: "screen-fixed (flow none)" };

export class VideoTab {
  constructor({ editor, limits }) {
    this.editor = editor;
    this.limits = limits;
    this.canvas = document.getElementById("video-canvas");
    this.stage = document.getElementById("video-stage");
    this.busy = document.getElementById("video-busy");
    this.scrub = document.getElementById("video-frame");
    this.show = document.getElementById("video-show");
    this.progress = document.getElementById("video-progress");
    this.progressText = document.getElementById("video-progress-text");
    this.renderButton = document.getElementById("video-render");
    this.cancelButton = document.getElementById("video-cancel");
    this.link = document.getElementById("video-download");
    this.clip = null; // what the server said of the clip on show
    this.preview = null; // {bitmap, frames, width, height, rows, first}
    this.lastPreviewMs = 0; // the last preview's server time, the next one's estimate
    this.job = null; // the render under way or last finished
    this.inFlight = false;
    this.dirty = false;
    this.active = false;
    this.bind();
  }

  keeping() {
    return this.clip ? `; still showing ${this.clip.name}` : "";
  }

  async open(file) {
    if (file.size > this.limits.max_upload_bytes) {
      showError(`${file.name}: ${(file.size / 2 ** 20).toFixed(1)} MiB is over this server's limit of ${(this.limits.max_upload_bytes / 2 ** 20).toFixed(0)} MiB${this.keeping()}`);
      return;
    }
    const form = new FormData();
    form.append("video", file, file.name);
    const done = busy(this.busy);
    this.busy.textContent = "checking the video…";
    let info;
    try {
      info = await (await postForm("/api/video", form)).json();
    } catch (err) {
      // Refused: the clip and preview on show stay; the file is never sent again.
      showError(`${err instanceof HttpError ? err.message : `${file.name}: ${err.message}`}${this.keeping()}`);
      return;
    } finally {
      done();
      this.busy.hidden = true;
    }
    this.clip = info;
    this.forgetJob();
    document.getElementById("video-hint").hidden = true;
    const start = document.getElementById("video-start");
    start.max = String(Math.max(0, info.duration - FRAMES / info.fps).toFixed(2));
    start.value = "0";
    document.getElementById("video-info").textContent =
      `${info.name} ${info.width}×${info.height}, ${info.frames} frames at ${+info.fps.toFixed(3)} fps`;
    this.renderButton.disabled = false;
    this.refresh();
  }

  // The preview of the frames from the chosen start, for the current preset; one request in
  // flight, a change made meanwhile sent when it returns.
  async refresh() {
    if (!this.clip || !this.active) return;
    if (this.inFlight) { this.dirty = true; return; }
    const clip = this.clip;
    const body = {
      video: clip.video, preset: this.editor.preset, frames: FRAMES, size: PREVIEW_SIDE,
      start: Math.max(0, +document.getElementById("video-start").value || 0),
    };
    // Coming back to the tab with nothing changed shows the preview already here.
    const key = JSON.stringify(body);
    if (this.preview && this.preview.key === key) { this.paint(); return; }
    this.inFlight = true;
    this.dirty = false;
    const done = busy(this.busy);
    // Seconds so far, and the last preview's time as the estimate: frames and size are fixed,
    // so it is the same work but for the preset (a first preview has no estimate yet).
    const started = performance.now();
    const expected = this.lastPreviewMs;
    const elapsed = () => {
      const seconds = Math.round((performance.now() - started) / 1000);
      this.busy.textContent = expected
        ? `rendering ${FRAMES} frames both ways… ${seconds} s of about ${Math.max(1, Math.round(expected / 1000))} s`
        : `rendering ${FRAMES} frames both ways… ${seconds} s`;
    };
    elapsed();
    const ticker = setInterval(elapsed, 500);
    try {
      const response = await postJSON("/api/video/preview", body, { "X-Stylize-Preview": clientId });
      this.lastPreviewMs = +response.headers.get("X-Render-Ms") || this.lastPreviewMs;
      const bitmap = await createImageBitmap(await response.blob());
      if (clip !== this.clip) { bitmap.close(); return; } // another clip was opened meanwhile
      const [width, height] = response.headers.get("X-Frame-Size").split("x").map(Number);
      if (this.preview) this.preview.bitmap.close();
      this.preview = {
        bitmap, width, height, key, frames: +response.headers.get("X-Frames"),
        rows: response.headers.get("X-Rows").split(","), first: +response.headers.get("X-First-Frame"),
      };
      this.scrub.max = String(this.preview.frames - 1);
      if (+this.scrub.value > this.preview.frames - 1) this.scrub.value = "0";
      setStatus("status-render", msText(+response.headers.get("X-Render-Ms") || 0));
      // For people and tests: how many previews were shown, and of which clip.
      this.canvas.dataset.previews = String(+(this.canvas.dataset.previews || 0) + 1);
      this.canvas.dataset.previewFor = clip.name;
      this.paint();
    } catch (err) {
      if (err instanceof HttpError && err.status === 409) return; // superseded: dirty re-sends
      showError(`video preview: ${err.message}`);
    } finally {
      clearInterval(ticker);
      this.inFlight = false;
      done();
      this.busy.hidden = true;
      if (this.dirty) this.refresh();
    }
  }

  // The two rows the toggle picks, side by side (one above the other on a tall stage).
  panels() {
    return { pair: ["auto", "none"], source: ["source", "auto"], auto: ["auto"], none: ["none"] }[this.show.value];
  }

  paint() {
    const dpr = Math.min(2, window.devicePixelRatio || 1);
    const W = Math.max(1, Math.round(this.stage.clientWidth * dpr));
    const H = Math.max(1, Math.round(this.stage.clientHeight * dpr));
    if (this.canvas.width !== W || this.canvas.height !== H) { this.canvas.width = W; this.canvas.height = H; }
    const ctx = this.canvas.getContext("2d");
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, W, H);
    const p = this.preview;
    if (!p) return;
    const panels = this.panels();
    const column = Math.min(+this.scrub.value, p.frames - 1);
    // Side by side, to compare across; stacked on a narrow stage (phones), where side by side
    // would leave each frame a thumbnail.
    const gap = 4 * dpr;
    const rows = panels.length > 1 && (H > W || this.stage.clientWidth < NARROW_STAGE);
    this.canvas.dataset.layout = rows ? "rows" : "columns";
    const n = panels.length;
    const k = rows ? Math.min(W / p.width, (H - (n - 1) * gap) / (n * p.height))
      : Math.min((W - (n - 1) * gap) / (n * p.width), H / p.height);
    const w = p.width * k, h = p.height * k;
    panels.forEach((name, i) => {
      const row = p.rows.indexOf(name);
      const x = rows ? (W - w) / 2 : (W - panels.length * w - (panels.length - 1) * gap) / 2 + i * (w + gap);
      const y = rows ? (H - panels.length * h - (panels.length - 1) * gap) / 2 + i * (h + gap) : (H - h) / 2;
      ctx.drawImage(p.bitmap, column * p.width, row * p.height, p.width, p.height, x, y, w, h);
      ctx.font = `${12 * dpr}px system-ui, sans-serif`;
      const label = LABELS[name];
      ctx.fillStyle = "rgba(0,0,0,.65)";
      ctx.fillRect(x, y, ctx.measureText(label).width + 10 * dpr, 18 * dpr);
      ctx.fillStyle = "#e6e6e6";
      ctx.fillText(label, x + 5 * dpr, y + 13 * dpr);
    });
    this.canvas.setAttribute("aria-label", `frame ${p.first + column + 1} of ${this.clip.name}: ${panels.map((n) => LABELS[n]).join(" and ")}`);
  }

  // -- the render job ------------------------------------------------------------------------
  // A render still under way for the clip that was on show is cancelled: nobody would see it.
  forgetJob() {
    const job = this.job;
    if (job && ["queued", "running"].includes(job.state)) {
      postJSON(`/api/video/jobs/${job.job}/cancel`, {}).catch(() => {});
    }
    this.job = null;
    this.link.hidden = true;
    this.link.removeAttribute("href");
    this.progress.hidden = true;
    this.progressText.textContent = "";
  }

  async render() {
    if (!this.clip) { showError("open a video first"); return; }
    const size = document.getElementById("video-size").value;
    const body = {
      video: this.clip.video, preset: this.editor.preset,
      flow: document.getElementById("video-flow").value,
      size: size === "full" ? Math.max(this.clip.width, this.clip.height) : Math.min(+size, Math.max(this.clip.width, this.clip.height)),
    };
    this.forgetJob();
    this.renderButton.disabled = true;
    try {
      this.job = await (await postJSON("/api/video/render", body)).json();
    } catch (err) {
      this.renderButton.disabled = false;
      showError(`render: ${err.message}`);
      return;
    }
    this.job.presetName = this.editor.preset.name || "stylized";
    this.cancelButton.hidden = false;
    this.progress.hidden = false;
    this.showProgress(this.job);
    this.poll(this.job.job);
  }

  async poll(id) {
    while (this.job && this.job.job === id) {
      let state;
      try {
        state = await getJSON(`/api/video/jobs/${id}`);
      } catch (err) {
        showError(`render: ${err.message}`);
        state = { state: "failed" };
      }
      if (!this.job || this.job.job !== id) return;
      Object.assign(this.job, state);
      this.showProgress(state);
      if (!["queued", "running"].includes(state.state)) break;
      await new Promise((resolve) => setTimeout(resolve, POLL_MS));
    }
    this.finished();
  }

  showProgress(state) {
    this.progress.max = state.total || 1;
    this.progress.value = state.done || 0;
    const parts = [`${state.done} / ${state.total} frames`];
    if (state.fps) parts.push(`${state.fps < 1 ? state.fps.toFixed(2) : state.fps.toFixed(1)} frames/s`);
    if (state.left_s != null) parts.push(`${Math.ceil(state.left_s)} s left`);
    this.progressText.textContent = state.state === "queued" ? "waiting for the renderer…" : parts.join(" · ");
    this.progress.dataset.state = state.state;
  }

  finished() {
    const job = this.job;
    this.cancelButton.hidden = true;
    this.renderButton.disabled = !this.clip;
    if (!job) return;
    if (job.state === "done") {
      const stem = this.clip.name.replace(/\.[^.]*$/, "");
      this.link.href = job.result;
      this.link.download = `${stem}-${job.presetName.replace(/[^\w-]+/g, "_")}.mp4`;
      this.link.hidden = false;
      this.progressText.textContent = `done: ${job.total} frames, ${job.width}×${job.height}, in ${job.elapsed_s.toFixed(1)} s`;
    } else if (job.state === "cancelled") {
      this.progressText.textContent = `cancelled after ${job.done} of ${job.total} frames`;
    } else if (job.state === "failed") {
      this.progressText.textContent = "failed";
      if (job.error) showError(`render: ${job.error}`);
    }
  }

  async cancel() {
    if (!this.job) return;
    const done = busy(this.cancelButton);
    try {
      const state = await (await postJSON(`/api/video/jobs/${this.job.job}/cancel`, {})).json();
      Object.assign(this.job, state);
      this.showProgress(state);
    } catch (err) {
      showError(`cancel: ${err.message}`);
    } finally {
      done();
    }
  }

  activate() { this.active = true; this.paint(); this.refresh(); }
  deactivate() { this.active = false; this.stopPlaying(); }
  presetChanged() { this.refresh(); }

  stopPlaying() {
    clearInterval(this.player);
    this.player = null;
    document.getElementById("video-play").checked = false;
  }

  bind() {
    new ResizeObserver(() => { if (this.active) this.paint(); }).observe(this.stage);
    this.scrub.addEventListener("input", () => this.paint());
    this.show.addEventListener("change", () => this.paint());
    document.getElementById("video-play").addEventListener("change", (e) => {
      if (!e.target.checked) { this.stopPlaying(); return; }
      this.player = setInterval(() => {
        if (!this.preview) return;
        this.scrub.value = String((+this.scrub.value + 1) % this.preview.frames);
        this.paint();
      }, PLAY_MS);
    });
    document.getElementById("video-start").addEventListener("change", () => this.refresh());
    openFilesFrom(document.getElementById("video-file"), this.stage, (file) => this.open(file));
    this.renderButton.addEventListener("click", () => this.render());
    this.cancelButton.addEventListener("click", () => this.cancel());
  }
}
