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
  return Math.abs(value) >= 100 ? Math.round(value * 10) / 10 : +value.toPrecision(4);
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
