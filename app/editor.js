// The preset editor: one editor, one "document" per tab (the preset being edited and its
// undo/redo history). Its widgets: the preset list, gallery, save/load/import/export
// (preset-library.js), the distribution sliders (distribution-panel.js), the Gaussians and
// the kernel drawing (gaussian-panel.js, kernel.js); here are undo/redo and the photo
// settings JSON.

import { clone, showError } from "./api.js";
import { DistributionPanel } from "./distribution-panel.js";
import { GaussianPanel } from "./gaussian-panel.js";
import { drawKernel } from "./kernel.js";
import { PresetLibrary } from "./preset-library.js";

export function newDocument(data, base) {
  const preset = clone(data);
  return { preset, base, committed: JSON.stringify(preset), undo: [], redo: [], selected: 0 };
}

export class Editor {
  constructor(presets) {
    this.presets = presets; // [{name, kind, data, thumbnail, description}]
    this.doc = null;
    this.filter = () => true;
    this.listeners = [];
    this.el = (id) => document.getElementById(id);
    this.kernelCanvas = this.el("kernel-canvas");
    this.library = new PresetLibrary(this);
    this.distribution = new DistributionPanel(this);
    this.gaussians = new GaussianPanel(this);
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
    this.library.refresh();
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

  // A widget changed the preset (not yet an undo step): redraw and tell the tabs.
  edited() {
    this.drawKernel();
    this.library.markEdited();
    this.notify(false);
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

  // Undo/redo buttons and keys, the photo settings JSON (the widgets bind their own).
  bindStatic() {
    this.el("undo").addEventListener("click", () => this.undo());
    this.el("redo").addEventListener("click", () => this.redo());
    document.addEventListener("keydown", (e) => {
      const typing = ["INPUT", "TEXTAREA", "SELECT"].includes(document.activeElement.tagName)
        && document.activeElement.type !== "range";
      if (typing || !(e.ctrlKey || e.metaKey) || e.key.toLowerCase() !== "z" && e.key.toLowerCase() !== "y") return;
      e.preventDefault();
      if (e.key.toLowerCase() === "y" || e.shiftKey) this.redo(); else this.undo();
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
  }

  // -- controls -----------------------------------------------------------------------
  build() {
    const preset = this.preset;
    this.distribution.build();
    this.gaussians.build();
    const photo = preset.photo !== undefined;
    this.el("photo-settings-group").hidden = !photo;
    if (photo) this.el("photo-settings").value = JSON.stringify(preset.photo, null, 2);
    this.drawKernel();
    this.updateButtons();
    this.library.syncSelect();
  }

  drawKernel() {
    this.frame = drawKernel(this.kernelCanvas, this.preset, this.doc.selected);
  }
}
