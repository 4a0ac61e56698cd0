// The preset editor's input rows: a slider with a number box, and a colour (a picker and
// three linear values); plus the dotted paths ("weights.0", "offset.1") the rows edit
// presets through.

import { hexToLinear, linearToHex } from "./api.js";

const STEPS = 1000;

export function getPath(obj, path) {
  return path.split(".").reduce((node, part) => (node == null ? undefined : node[part]), obj);
}

export function setPath(obj, path, value) {
  const parts = path.split(".");
  const last = parts.pop();
  const node = parts.reduce((n, part) => n[part], obj);
  node[last] = value;
}

export function round(value) {
  if (Math.abs(value) < 1e-9) return 0; // rounding noise, e.g. 1 - 0.9 - 0.1, shows as 0
  return Math.abs(value) >= 100 ? Math.round(value * 10) / 10 : +value.toPrecision(4);
}

// Arrow keys move a range input by 1 % of its travel, with Shift by 0.1 % (the browser's own
// step is 0.1 % of these sliders: too fine to get anywhere by keyboard). Each press is one
// input and one change, as the browser's own keys fire.
export function arrowSteps(range) {
  range.addEventListener("keydown", (e) => {
    const sign = { ArrowRight: 1, ArrowUp: 1, ArrowLeft: -1, ArrowDown: -1 }[e.key];
    if (!sign || e.ctrlKey || e.metaKey || e.altKey) return;
    e.preventDefault();
    const min = +range.min, max = +range.max;
    const value = Math.min(max, Math.max(min, +range.value + sign * (max - min) * (e.shiftKey ? 0.001 : 0.01)));
    if (value === +range.value) return;
    range.value = String(value);
    range.dispatchEvent(new Event("input", { bubbles: true }));
    range.dispatchEvent(new Event("change", { bubbles: true }));
  });
}

// A slider with a number box; log sliders map [0, STEPS] to [min, max] geometrically.
export function slider(spec, value, onInput, onCommit) {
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
  arrowSteps(range);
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
  // Screen readers say the value, not the slider's position in [0, STEPS].
  const tell = (v) => range.setAttribute("aria-valuetext", String(round(v)));
  const show = (v) => { range.value = toRange(v); box.value = round(v); tell(v); };
  show(value);
  range.show = show; // lets a linked slider (weight min/max) be moved from outside
  const clampHard = (v) => (spec.hard ? Math.min(spec.hard[1], Math.max(spec.hard[0], v)) : v);
  range.addEventListener("input", () => { const v = fromRange(+range.value); box.value = v; tell(v); onInput(v); });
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
export function colorRow(labelText, rgb, onInput, onCommit) {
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
