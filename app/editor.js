// The preset editor: sliders for the distribution and each Gaussian, the kernel drawing,
// undo/redo, and save/load/import/export. One editor, one "document" per tab.

import { clone, download, hexToLinear, linearToHex, postJSON, showError } from "./api.js";
import { drawKernel, kernelFrame } from "./kernel.js";

const PI = Math.PI;
// Slider ranges are what is useful to drag through; the server validates the full ranges
// (stylize/model.py), and a slider widens to show a value outside its range.
const DISTRIBUTION = [
  { key: "frequency", label: "frequency", min: 0.5, max: 256, log: true, hard: [1e-3, 4096] },
  { key: "impulses_per_cell", label: "impulses/cell", min: 1, max: 32, step: 1, hard: [1, 64] },
  { key: "density", label: "density", min: 0, max: 1 },
  { key: "jitter", label: "jitter", min: 0, max: 1 },
  { key: "weights.0", label: "weight min", min: -1, max: 2, hard: [-100, 100] },
  { key: "weights.1", label: "weight max", min: -1, max: 2, hard: [-100, 100] },
  { key: "rotation", label: "rotation", min: -PI, max: PI, def: 0, hard: [-100, 100] },
  { key: "rotation_randomness", label: "rot. random", min: 0, max: 1, def: 0 },
  { key: "scale", label: "scale", min: 0.05, max: 4, log: true, def: 1, hard: [1e-3, 16] },
  { key: "scale_randomness", label: "scale random", min: 0, max: 2, def: 0, hard: [0, 4] },
  { key: "bump", label: "bump", min: 0, max: 0.1, def: 0.02, hard: [0, 100] },
  { key: "filter_reach", label: "filter reach", min: 0.25, max: 4, def: 1.5 },
];
const GAUSSIAN = [
  { key: "amplitude", label: "amplitude", min: -2, max: 2, hard: [-100, 100] },
  { key: "offset.0", label: "offset x", min: -1, max: 1, hard: [-4, 4] },
  { key: "offset.1", label: "offset y", min: -1, max: 1, hard: [-4, 4] },
  { key: "scale.0", label: "σ long", min: 0.005, max: 1, log: true, hard: [1e-3, 4] },
  { key: "scale.1", label: "σ short", min: 0.005, max: 1, log: true, hard: [1e-3, 4] },
  { key: "angle", label: "angle", min: -PI, max: PI, hard: [-100, 100] },
];
const MAX_GAUSSIANS = 16;
const SAVED_KEY = "stylize.saved.v1";
const STEPS = 1000;

function getPath(obj, path) {
  return path.split(".").reduce((node, part) => (node == null ? undefined : node[part]), obj);
}

function setPath(obj, path, value) {
  const parts = path.split(".");
  const last = parts.pop();
  const node = parts.reduce((n, part) => n[part], obj);
  node[last] = value;
}

function round(value) {
  return Math.abs(value) >= 100 ? Math.round(value * 10) / 10 : +value.toPrecision(4);
}

export function newDocument(data, base) {
  const preset = clone(data);
  return { preset, base, committed: JSON.stringify(preset), undo: [], redo: [], selected: 0 };
}

export function loadSaved() {
  try {
    return JSON.parse(localStorage.getItem(SAVED_KEY) || "{}");
  } catch (_) {
    return {};
  }
}

function storeSaved(saved) {
  localStorage.setItem(SAVED_KEY, JSON.stringify(saved));
}

// A slider with a number box; log sliders map [0, STEPS] to [min, max] geometrically.
function slider(spec, value, onInput, onCommit) {
  const row = document.createElement("div");
  row.className = "slider";
  const label = document.createElement("label");
  label.textContent = spec.label;
  const range = document.createElement("input");
  range.type = "range";
  range.min = 0;
  range.max = STEPS;
  range.dataset.key = spec.key;
  range.setAttribute("aria-label", spec.label);
  const box = document.createElement("input");
  box.type = "number";
  box.step = "any";
  box.setAttribute("aria-label", spec.label + " value");
  const lo = Math.min(spec.min, value), hi = Math.max(spec.max, value);
  const log = spec.log && lo > 0;
  const toRange = (v) => (log ? Math.log(v / lo) / Math.log(hi / lo) : (v - lo) / (hi - lo)) * STEPS;
  const fromRange = (r) => {
    const t = r / STEPS;
    let v = log ? lo * Math.pow(hi / lo, t) : lo + t * (hi - lo);
    if (spec.step === 1) v = Math.round(v);
    return round(v);
  };
  const show = (v) => { range.value = toRange(v); box.value = round(v); };
  show(value);
  range.show = show; // lets a linked slider (weight min/max) be moved from outside
  const clampHard = (v) => (spec.hard ? Math.min(spec.hard[1], Math.max(spec.hard[0], v)) : v);
  range.addEventListener("input", () => { const v = fromRange(+range.value); box.value = v; onInput(v); });
  range.addEventListener("change", () => onCommit());
  box.addEventListener("change", () => {
    if (box.value === "" || !isFinite(+box.value)) { show(value); return; }
    let v = clampHard(+box.value);
    if (spec.step === 1) v = Math.round(v);
    show(v);
    onInput(v);
    onCommit();
  });
  row.append(label, range, box);
  return row;
}

// A colour: a picker (sRGB) and three linear values (which may leave [0, 1]: negative
// colours subtract, as in the terrazzo preset).
function colorRow(labelText, rgb, onInput, onCommit) {
  const row = document.createElement("div");
  row.className = "colors";
  const label = document.createElement("label");
  label.textContent = labelText;
  const picker = document.createElement("input");
  picker.type = "color";
  picker.value = linearToHex(rgb);
  picker.setAttribute("aria-label", labelText);
  const boxes = rgb.map((v, i) => {
    const box = document.createElement("input");
    box.type = "number";
    box.step = "0.01";
    box.value = round(v);
    box.setAttribute("aria-label", `${labelText} ${"rgb"[i]}`);
    box.addEventListener("change", () => {
      const value = boxes.map((b) => Math.max(-10, Math.min(10, +b.value || 0)));
      picker.value = linearToHex(value);
      onInput(value);
      onCommit();
    });
    return box;
  });
  picker.addEventListener("input", () => {
    const value = hexToLinear(picker.value);
    boxes.forEach((b, i) => { b.value = value[i]; });
    onInput(value);
  });
  picker.addEventListener("change", () => onCommit());
  row.append(label, picker, ...boxes);
  return row;
}

export class Editor {
  constructor(presets) {
    this.presets = presets; // [{name, kind, data, thumbnail, description}]
    this.doc = null;
    this.filter = () => true;
    this.listeners = [];
    this.el = (id) => document.getElementById(id);
    this.kernelCanvas = this.el("kernel-canvas");
    this.bindStatic();
  }

  // -- documents ----------------------------------------------------------------------
  onChange(listener) { this.listeners.push(listener); }

  notify(final) {
    for (const listener of this.listeners) listener(this.doc, final);
  }

  setDocument(doc, filter) {
    this.doc = doc;
    this.filter = filter || (() => true);
    this.refreshPresetList();
    this.build();
  }

  get preset() { return this.doc.preset; }

  // Start a new undo step if the preset changed since the last one.
  commit() {
    const doc = this.doc;
    const now = JSON.stringify(doc.preset);
    if (now !== doc.committed) {
      doc.undo.push(doc.committed);
      if (doc.undo.length > 200) doc.undo.shift();
      doc.committed = now;
      doc.redo = [];
    }
    this.updateButtons();
    this.notify(true);
  }

  replace(data, base) {
    this.doc.preset = clone(data);
    if (base !== undefined) this.doc.base = base;
    this.doc.selected = 0;
    this.build();
    this.commit();
  }

  step(from, to) {
    const doc = this.doc;
    if (!from.length) return;
    to.push(JSON.stringify(doc.preset));
    doc.preset = JSON.parse(from.pop());
    doc.committed = JSON.stringify(doc.preset);
    doc.selected = Math.min(doc.selected, doc.preset.kernel.length - 1);
    this.build();
    this.notify(true);
  }

  undo() { this.step(this.doc.undo, this.doc.redo); }
  redo() { this.step(this.doc.redo, this.doc.undo); }

  updateButtons() {
    this.el("undo").disabled = !this.doc.undo.length;
    this.el("redo").disabled = !this.doc.redo.length;
  }

  // -- preset list, gallery, save/load ------------------------------------------------
  refreshPresetList() {
    const select = this.el("preset-select");
    select.innerHTML = "";
    const bundled = document.createElement("optgroup");
    bundled.label = "bundled";
    for (const p of this.presets.filter((p) => this.filter(p))) {
      bundled.append(new Option(p.name, "b:" + p.name));
    }
    select.append(bundled);
    const saved = loadSaved();
    if (Object.keys(saved).length) {
      const group = document.createElement("optgroup");
      group.label = "saved in this browser";
      for (const name of Object.keys(saved).sort()) group.append(new Option(name, "s:" + name));
      select.append(group);
    }
    const custom = new Option("(edited)", "", false, false);
    custom.disabled = true;
    select.append(custom);
    this.syncSelect();

    const gallery = this.el("gallery");
    gallery.innerHTML = "";
    for (const p of this.presets.filter((p) => this.filter(p))) {
      const button = document.createElement("button");
      button.title = p.description || p.name;
      button.dataset.preset = p.name;
      const img = document.createElement("img");
      img.src = p.thumbnail;
      img.alt = p.name;
      img.loading = "lazy";
      const label = document.createElement("span");
      label.textContent = p.name;
      button.append(img, label);
      button.addEventListener("click", () => this.loadBundled(p.name));
      gallery.append(button);
    }
  }

  syncSelect() {
    const select = this.el("preset-select");
    const base = this.doc.base;
    const value = base ? "b:" + base : (this.doc.savedName ? "s:" + this.doc.savedName : "");
    select.value = value;
    if (select.value !== value) select.value = "";
    for (const b of this.el("gallery").querySelectorAll("button")) {
      b.classList.toggle("active", b.dataset.preset === base);
    }
    const description = this.preset.description || "";
    this.el("preset-description").textContent = description;
  }

  loadBundled(name) {
    const entry = this.presets.find((p) => p.name === name);
    if (!entry) return;
    this.doc.savedName = null;
    this.replace(entry.data, name);
  }

  bindStatic() {
    this.el("preset-select").addEventListener("change", (e) => {
      const value = e.target.value;
      if (value.startsWith("b:")) this.loadBundled(value.slice(2));
      else if (value.startsWith("s:")) {
        const saved = loadSaved()[value.slice(2)];
        if (saved) { this.doc.savedName = value.slice(2); this.replace(saved.data, saved.base || null); }
      }
    });
    this.el("undo").addEventListener("click", () => this.undo());
    this.el("redo").addEventListener("click", () => this.redo());
    this.el("reset").addEventListener("click", () => {
      if (this.doc.base) this.loadBundled(this.doc.base);
    });
    this.el("save").addEventListener("click", () => {
      const name = this.el("save-name").value.trim() || this.preset.name || "my preset";
      const saved = loadSaved();
      saved[name] = { data: clone(this.preset), base: this.doc.base };
      storeSaved(saved);
      this.doc.savedName = name;
      this.refreshPresetList();
      this.el("preset-select").value = "s:" + name;
    });
    this.el("delete-saved").addEventListener("click", () => {
      const value = this.el("preset-select").value;
      if (!value.startsWith("s:")) { showError("select a saved preset to forget"); return; }
      const saved = loadSaved();
      delete saved[value.slice(2)];
      storeSaved(saved);
      this.doc.savedName = null;
      this.refreshPresetList();
    });
    this.el("export").addEventListener("click", () => {
      const blob = new Blob([JSON.stringify(this.preset, null, 2) + "\n"], { type: "application/json" });
      download(blob, (this.preset.name || "preset").replace(/[^\w-]+/g, "_") + ".json");
    });
    this.el("import").addEventListener("change", async (e) => {
      const file = e.target.files[0];
      e.target.value = "";
      if (!file) return;
      try {
        const data = JSON.parse(await file.text());
        // The server checks every field and range, so an import is never half-valid.
        const response = await postJSON("/api/presets/validate", data);
        const checked = (await response.json()).preset;
        this.doc.savedName = null;
        this.replace(checked, null);
      } catch (err) {
        showError(`import ${file.name}: ${err.message}`);
      }
    });
    document.addEventListener("keydown", (e) => {
      const typing = ["INPUT", "TEXTAREA", "SELECT"].includes(document.activeElement.tagName)
        && document.activeElement.type !== "range";
      if (typing || !(e.ctrlKey || e.metaKey) || e.key.toLowerCase() !== "z" && e.key.toLowerCase() !== "y") return;
      e.preventDefault();
      if (e.key.toLowerCase() === "y" || e.shiftKey) this.redo(); else this.undo();
    });
    this.el("add-gaussian").addEventListener("click", () => {
      const kernel = this.preset.kernel;
      if (kernel.length >= MAX_GAUSSIANS) { showError(`a kernel has at most ${MAX_GAUSSIANS} Gaussians`); return; }
      const source = kernel[this.doc.selected] || kernel[0];
      const g = clone(source);
      g.offset = [round(g.offset[0] + 0.1), round(g.offset[1] + 0.1)];
      kernel.push(g);
      this.doc.selected = kernel.length - 1;
      this.build();
      this.commit();
    });
    this.el("remove-gaussian").addEventListener("click", () => {
      const kernel = this.preset.kernel;
      if (kernel.length <= 1) { showError("a kernel needs at least one Gaussian"); return; }
      kernel.splice(this.doc.selected, 1);
      this.doc.selected = Math.max(0, this.doc.selected - 1);
      this.build();
      this.commit();
    });
    this.el("photo-settings").addEventListener("change", (e) => {
      try {
        const value = JSON.parse(e.target.value);
        if (typeof value !== "object" || Array.isArray(value) || value === null) throw new Error("expected a JSON object");
        this.preset.photo = value;
        this.commit();
      } catch (err) {
        showError(`photo settings: ${err.message}`);
      }
    });
    this.bindKernelDrag();
  }

  // -- controls -----------------------------------------------------------------------
  build() {
    const preset = this.preset;
    const live = () => { this.drawKernel(); this.syncSelectEdited(); this.notify(false); };
    const commit = () => this.commit();

    const distribution = this.el("distribution");
    distribution.innerHTML = "";
    for (const spec of DISTRIBUTION) {
      const current = getPath(preset, spec.key);
      const value = current === undefined ? spec.def : current;
      distribution.append(slider(spec, value, (v) => {
        setPath(preset, spec.key, v);
        if (spec.key.startsWith("weights.")) this.orderWeights(spec.key);
        live();
      }, commit));
    }
    const mode = document.createElement("div");
    mode.className = "slider";
    const modeLabel = document.createElement("label");
    modeLabel.textContent = "rotation mode";
    const modeSelect = document.createElement("select");
    modeSelect.setAttribute("aria-label", "rotation mode");
    for (const m of ["constant", "mirror"]) modeSelect.append(new Option(m, m));
    modeSelect.value = preset.rotation_mode || "constant";
    modeSelect.addEventListener("change", () => { preset.rotation_mode = modeSelect.value; live(); commit(); });
    mode.append(modeLabel, modeSelect);
    const seedRow = document.createElement("div");
    seedRow.className = "slider";
    const seedLabel = document.createElement("label");
    seedLabel.textContent = "seed";
    const seed = document.createElement("input");
    seed.type = "number";
    seed.min = 0;
    seed.step = 1;
    seed.value = preset.seed;
    seed.setAttribute("aria-label", "seed");
    const setSeed = (value) => {
      preset.seed = Math.max(0, Math.min(2 ** 32 - 1, Math.round(+value || 0)));
      seed.value = preset.seed;
      live();
      commit();
    };
    seed.addEventListener("change", () => setSeed(seed.value));
    const reseed = document.createElement("button");
    reseed.textContent = "new";
    reseed.title = "a new random seed";
    reseed.addEventListener("click", () => setSeed(Math.floor(Math.random() * 100000)));
    seedRow.append(seedLabel, seed, reseed);
    distribution.append(mode, seedRow);
    distribution.append(colorRow("background", preset.background || [0, 0, 0], (v) => { preset.background = v; live(); }, commit));
    distribution.append(colorRow("colour", preset.color || [1, 1, 1], (v) => { preset.color = v; live(); }, commit));

    this.buildGaussian();
    const photo = preset.photo !== undefined;
    this.el("photo-settings-group").hidden = !photo;
    if (photo) this.el("photo-settings").value = JSON.stringify(preset.photo, null, 2);
    this.drawKernel();
    this.updateButtons();
    this.syncSelect();
  }

  orderWeights(changed) {
    const w = this.preset.weights;
    if (w[0] > w[1]) {
      if (changed === "weights.0") w[1] = w[0]; else w[0] = w[1];
      for (const [i, key] of [[0, "weights.0"], [1, "weights.1"]]) {
        const range = this.el("distribution").querySelector(`input[data-key="${key}"]`);
        if (range && key !== changed) range.show(w[i]);
      }
    }
  }

  syncSelectEdited() {
    if (JSON.stringify(this.preset) !== this.doc.committed) this.el("preset-select").value = "";
  }

  buildGaussian() {
    const preset = this.preset;
    const doc = this.doc;
    const tabs = this.el("gaussian-tabs");
    tabs.innerHTML = "";
    preset.kernel.forEach((_, i) => {
      const b = document.createElement("button");
      b.textContent = String(i + 1);
      b.title = `Gaussian ${i + 1}`;
      b.classList.toggle("active", i === doc.selected);
      b.addEventListener("click", () => { doc.selected = i; this.buildGaussian(); this.drawKernel(); });
      tabs.append(b);
    });
    this.el("kernel-count").textContent = `${preset.kernel.length} Gaussian${preset.kernel.length > 1 ? "s" : ""}`;
    const box = this.el("gaussian");
    box.innerHTML = "";
    const g = preset.kernel[doc.selected];
    const live = () => { this.drawKernel(); this.syncSelectEdited(); this.notify(false); };
    for (const spec of GAUSSIAN) {
      box.append(slider(spec, getPath(g, spec.key), (v) => { setPath(g, spec.key, v); live(); }, () => this.commit()));
    }
    const own = document.createElement("label");
    const check = document.createElement("input");
    check.type = "checkbox";
    check.checked = Array.isArray(g.color);
    own.append(check, " own colour");
    check.addEventListener("change", () => {
      if (check.checked) g.color = clone(preset.color || [1, 1, 1]); else delete g.color;
      this.buildGaussian();
      live();
      this.commit();
    });
    box.append(own);
    if (Array.isArray(g.color)) {
      box.append(colorRow("colour", g.color, (v) => { g.color = v; live(); }, () => this.commit()));
    }
  }

  drawKernel() {
    this.frame = drawKernel(this.kernelCanvas, this.preset, this.doc.selected);
  }

  bindKernelDrag() {
    const canvas = this.kernelCanvas;
    let dragging = false;
    const position = (e) => {
      const rect = canvas.getBoundingClientRect();
      return [(e.clientX - rect.left) * canvas.width / rect.width, (e.clientY - rect.top) * canvas.height / rect.height];
    };
    canvas.addEventListener("pointerdown", (e) => {
      const [px, py] = position(e);
      const frame = kernelFrame(canvas, this.preset);
      // Pick the Gaussian whose centre is nearest the click, else keep the selection.
      let best = -1, bestDistance = 12;
      this.preset.kernel.forEach((g, i) => {
        const [cx, cy] = frame.toCanvas(g.offset[0], g.offset[1]);
        const d = Math.hypot(cx - px, cy - py);
        if (d < bestDistance) { best = i; bestDistance = d; }
      });
      if (best >= 0 && best !== this.doc.selected) { this.doc.selected = best; this.buildGaussian(); }
      this.dragFrame = frame; // keep the scale fixed while dragging
      dragging = true;
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!dragging) return;
      const [px, py] = position(e);
      const [x, y] = this.dragFrame.toKernel(px, py);
      const g = this.preset.kernel[this.doc.selected];
      g.offset = [round(Math.max(-4, Math.min(4, x))), round(Math.max(-4, Math.min(4, y)))];
      this.drawKernel();
      this.notify(false);
    });
    const end = () => {
      if (!dragging) return;
      dragging = false;
      this.buildGaussian();
      this.commit();
    };
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
  }
}
