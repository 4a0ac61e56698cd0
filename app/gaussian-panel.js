// The preset editor's kernel panel: one tab per Gaussian, the selected Gaussian's sliders
// and own colour, adding and removing Gaussians, and picking and dragging Gaussians on the
// kernel drawing (kernel.js draws it).

import { clone, showError } from "./api.js";
import { kernelFrame } from "./kernel.js";
import { colorRow, getPath, round, setPath, slider } from "./sliders.js";

const GAUSSIAN = [
  { key: "amplitude", label: "amplitude", min: -2, max: 2, hard: [-100, 100] },
  { key: "offset.0", label: "offset x", min: -1, max: 1, hard: [-4, 4] },
  { key: "offset.1", label: "offset y", min: -1, max: 1, hard: [-4, 4] },
  { key: "scale.0", label: "σ long", min: 0.005, max: 1, log: true, hard: [1e-3, 4] },
  { key: "scale.1", label: "σ short", min: 0.005, max: 1, log: true, hard: [1e-3, 4] },
  { key: "angle", label: "angle", min: -Math.PI, max: Math.PI, hard: [-100, 100] },
];
const MAX_GAUSSIANS = 16;

export class GaussianPanel {
  constructor(editor) {
    this.editor = editor;
    this.bindButtons();
    this.bindKernelDrag();
  }

  // The selected Gaussian's tab, sliders and colour (the distribution panel is untouched).
  build() {
    const editor = this.editor;
    const preset = editor.preset;
    const doc = editor.doc;
    const tabs = editor.el("gaussian-tabs");
    tabs.innerHTML = "";
    preset.kernel.forEach((_, i) => {
      const b = document.createElement("button");
      b.textContent = String(i + 1);
      b.title = `Gaussian ${i + 1}`;
      b.classList.toggle("active", i === doc.selected);
      b.addEventListener("click", () => { doc.selected = i; this.build(); editor.drawKernel(); });
      tabs.append(b);
    });
    editor.el("kernel-count").textContent = `${preset.kernel.length} Gaussian${preset.kernel.length > 1 ? "s" : ""}`;
    const box = editor.el("gaussian");
    box.innerHTML = "";
    const g = preset.kernel[doc.selected];
    const live = () => editor.edited();
    for (const spec of GAUSSIAN) {
      box.append(slider(spec, getPath(g, spec.key), (v) => { setPath(g, spec.key, v); live(); }, () => editor.commit()));
    }
    const own = document.createElement("label");
    const check = document.createElement("input");
    check.type = "checkbox";
    check.checked = Array.isArray(g.color);
    own.append(check, " own colour");
    check.addEventListener("change", () => {
      if (check.checked) g.color = clone(preset.color || [1, 1, 1]); else delete g.color;
      this.build();
      live();
      editor.commit();
    });
    box.append(own);
    if (Array.isArray(g.color)) {
      box.append(colorRow("colour", g.color, (v) => { g.color = v; live(); }, () => editor.commit()));
    }
  }

  bindButtons() {
    const editor = this.editor;
    editor.el("add-gaussian").addEventListener("click", () => {
      const kernel = editor.preset.kernel;
      if (kernel.length >= MAX_GAUSSIANS) { showError(`a kernel has at most ${MAX_GAUSSIANS} Gaussians`); return; }
      const source = kernel[editor.doc.selected] || kernel[0];
      const g = clone(source);
      g.offset = [round(g.offset[0] + 0.1), round(g.offset[1] + 0.1)];
      kernel.push(g);
      editor.doc.selected = kernel.length - 1;
      editor.build();
      editor.commit();
    });
    editor.el("remove-gaussian").addEventListener("click", () => {
      const kernel = editor.preset.kernel;
      if (kernel.length <= 1) { showError("a kernel needs at least one Gaussian"); return; }
      kernel.splice(editor.doc.selected, 1);
      editor.doc.selected = Math.max(0, editor.doc.selected - 1);
      editor.build();
      editor.commit();
    });
  }

  bindKernelDrag() {
    const editor = this.editor;
    const canvas = editor.kernelCanvas;
    let dragging = false;
    const position = (e) => {
      const rect = canvas.getBoundingClientRect();
      return [(e.clientX - rect.left) * canvas.width / rect.width, (e.clientY - rect.top) * canvas.height / rect.height];
    };
    canvas.addEventListener("pointerdown", (e) => {
      const [px, py] = position(e);
      const frame = kernelFrame(canvas, editor.preset);
      // Pick the Gaussian whose centre is nearest the click, else keep the selection.
      let best = -1, bestDistance = 12;
      editor.preset.kernel.forEach((g, i) => {
        const [cx, cy] = frame.toCanvas(g.offset[0], g.offset[1]);
        const d = Math.hypot(cx - px, cy - py);
        if (d < bestDistance) { best = i; bestDistance = d; }
      });
      if (best >= 0 && best !== editor.doc.selected) { editor.doc.selected = best; this.build(); }
      this.dragFrame = frame; // keep the scale fixed while dragging
      dragging = true;
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!dragging) return;
      const [px, py] = position(e);
      const [x, y] = this.dragFrame.toKernel(px, py);
      const g = editor.preset.kernel[editor.doc.selected];
      g.offset = [round(Math.max(-4, Math.min(4, x))), round(Math.max(-4, Math.min(4, y)))];
      editor.drawKernel();
      editor.notify(false);
    });
    const end = () => {
      if (!dragging) return;
      dragging = false;
      this.build();
      editor.commit();
    };
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
  }
}
