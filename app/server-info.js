// The "about this server" panel: what /healthz says of the renderer, the features and the
// limits. A renderer's name is long and of use only now and then: it has no place in the
// one-line top bar, and the limits need words to be read at all.

import { readout } from "./api.js";

const FEATURES = {
  texture: "textures", photo: "photos", stream: "the live stream", mesh: "meshes",
  live: "live frames", video: "videos",
};

const mib = (bytes) => `${readout(bytes / 2 ** 20)} MiB`;
const mpx = (pixels) => `${readout(pixels / 1e6)} Mpx`;
// Texture downloads are bounded as a square: 4096² says more than 16.8 Mpx.
const square = (pixels) => {
  const side = Math.round(Math.sqrt(pixels));
  return side * side === pixels ? `${mpx(pixels)} (${side}²)` : mpx(pixels);
};

// Each limit of /healthz in words: [what it bounds, how much]. A limit the page does not
// know yet is still listed, by its key.
const LIMITS = {
  max_upload_bytes: (v) => ["Uploads", `up to ${mib(v)} a file`],
  max_upload_pixels: (v) => ["Uploaded pictures", `up to ${mpx(v)}`],
  max_texture_pixels: (v) => ["Texture downloads", `up to ${square(v)}`],
  max_stream_pixels: (v) => ["Live frames", `up to ${mpx(v)}`],
  max_queued_pixels: (v) => ["Work in flight", `${mpx(v)} at once`],
  header_timeout_s: (v) => ["Request headers", `within ${readout(v)} s`],
  body_timeout_s: (v) => ["Request bodies", `within ${readout(v)} s`],
  max_connections: (v) => ["Connections", `${readout(v)} at once`],
  max_video_frames: (v) => ["Video length", `up to ${readout(v)} frames`],
  max_video_frame_pixels: (v) => ["Video frames", `up to ${mpx(v)} each`],
  max_video_jobs: (v) => ["Video renders", `${readout(v)} at once`],
};

function listed(words, conjunction = "and") {
  return words.length > 1
    ? `${words.slice(0, -1).join(", ")} ${conjunction} ${words[words.length - 1]}` : words.join("");
}

function row(list, term, value) {
  const group = document.createElement("div");
  const dt = document.createElement("dt");
  const dd = document.createElement("dd");
  dt.textContent = term;
  dd.textContent = value;
  group.append(dt, dd);
  list.append(group);
}

export class ServerInfo {
  constructor() {
    this.toggle = document.getElementById("info-toggle");
    this.panel = document.getElementById("info-panel");
    this.toggle.addEventListener("click", () => (this.isOpen ? this.close(false) : this.open()));
    document.getElementById("info-close").addEventListener("click", () => this.close(true));
    document.addEventListener("keydown", (e) => {
      if (e.key !== "Escape" || !this.isOpen) return;
      // The focus goes back to the button only from the panel (or the button itself): an
      // Escape meant for a control elsewhere must not move the focus away from it.
      const here = this.panel.contains(document.activeElement) || document.activeElement === this.toggle
        || document.activeElement === document.body;
      this.close(here);
    });
    // A click elsewhere puts it away, as with any popup.
    document.addEventListener("pointerdown", (e) => {
      if (this.isOpen && !this.panel.contains(e.target) && !this.toggle.contains(e.target)) this.close(false);
    });
  }

  get isOpen() { return !this.panel.hidden; }

  open() {
    this.panel.hidden = false;
    this.toggle.setAttribute("aria-expanded", "true");
    // Into the panel, so that a screen reader reads it and Tab goes on to its close button.
    this.panel.focus();
  }

  close(refocus) {
    this.panel.hidden = true;
    this.toggle.setAttribute("aria-expanded", "false");
    if (refocus) this.toggle.focus();
  }

  show(health) {
    const gl = health.gl || {};
    document.getElementById("info-gl-renderer").textContent = health.gl
      ? gl.renderer : `unavailable: ${health.gl_error || "no OpenGL context yet"}`;
    for (const key of ["vendor", "version"]) {
      document.getElementById(`info-gl-${key}`).textContent = gl[key] || "";
      document.getElementById(`info-gl-${key}-row`).hidden = !gl[key];
    }
    document.getElementById("info-version").textContent = health.version || "unknown";
    const features = Object.entries(health.features || {});
    const offered = features.filter(([, on]) => on).map(([name]) => FEATURES[name] || name);
    const missing = features.filter(([, on]) => !on).map(([name]) => FEATURES[name] || name);
    document.getElementById("info-features").textContent = (offered.length ? listed(offered) : "nothing")
      + (missing.length ? `; no ${listed(missing, "or")} here` : "");
    const limits = document.getElementById("info-limits");
    limits.replaceChildren();
    for (const [key, value] of Object.entries(health.limits || {})) {
      if (typeof value !== "number") continue;
      const [term, words] = LIMITS[key] ? LIMITS[key](value) : [key.replace(/_/g, " "), readout(value)];
      row(limits, term, words);
    }
  }
}
