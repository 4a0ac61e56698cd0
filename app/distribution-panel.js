// The preset editor's distribution panel: how impulses are scattered (frequency, density,
// jitter, weights, rotation, scale...), the rotation mode, the seed, the background and the
// colour (of every Gaussian without its own).

import { colorRow, getPath, setPath, slider } from "./sliders.js";

const PI = Math.PI;
// Slider ranges are what is useful to drag through; the server validates the full ranges
// (stylize/engine/model.py), and a slider widens to show a value outside its range.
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

export class DistributionPanel {
  constructor(editor) {
    this.editor = editor;
  }

  build() {
    const editor = this.editor;
    const preset = editor.preset;
    const live = () => editor.edited();
    const commit = () => editor.commit();

    const distribution = editor.el("distribution");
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
  }

  // Keep weight min <= weight max: dragging one past the other moves the other along.
  orderWeights(changed) {
    const w = this.editor.preset.weights;
    if (w[0] > w[1]) {
      if (changed === "weights.0") w[1] = w[0]; else w[0] = w[1];
      for (const [i, key] of [[0, "weights.0"], [1, "weights.1"]]) {
        const range = this.editor.el("distribution").querySelector(`input[data-key="${key}"]`);
        if (range && key !== changed) range.show(w[i]);
      }
    }
  }
}
