// The preset editor: one editor over the working preset the tabs share (shared-preset.js);
// its "document" is the current tab's view of it (the shared preset with the tab's overrides)
// and the one undo/redo history. Its widgets: the preset list, gallery, save/load/import/export
// (preset-library.js), the distribution sliders (distribution-panel.js), the Gaussians and
// the kernel drawing (gaussian-panel.js, kernel.js); here are undo/redo and the photo
// settings JSON.

import { clone, showError } from "./api.js";
import { DistributionPanel } from "./distribution-panel.js";
import { GaussianPanel } from "./gaussian-panel.js";
import { drawKernel } from "./kernel.js";
import { PresetLibrary } from "./preset-library.js";

export class Editor {
  constructor(presets) {
    this.presets = presets; // [{name, kind, data, thumbnail, description}]
    this.store = null; // SharedPreset, given by useStore before the first tab is shown
    this.tab = null;
    this.tabLabels = {};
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

  // tabLabels: tab name -> what to call it ("Mesh").
  useStore(store, tabLabels) {
    this.store = store;
    this.tabLabels = tabLabels;
  }

  // Show a tab's view of the working preset; filter picks the presets its gallery lists.
  show(tab, filter) {
    this.tab = tab;
    this.filter = filter || (() => true);
    this.doc = this.store.document(tab, this.doc ? this.doc.selected : 0);
    this.el("edit-local").checked = !!this.store.local[tab];
    this.library.refresh();
    this.build();
  }

  // The store changed: the document again from it (the selected Gaussian kept).
  reload() {
    const { savedName } = this.doc;
    this.doc = this.store.document(this.tab, this.doc.selected);
    if (this.doc.savedName == null) this.doc.savedName = savedName;
  }

  get preset() { return this.doc.preset; }

  // Start a new undo step if the preset changed since the last one.
  commit() {
    if (this.store.commit(this.doc)) this.reload();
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
    this.store.replace(this.doc, clone(data), base === undefined ? this.doc.base : base,
      this.doc.savedName || null);
    this.doc.selected = 0;
    this.reload();
    this.build();
    this.notify(true);
  }

  // Undo and redo walk the one history of every tab.
  step(forward) {
    if (!(forward ? this.store.stepForward() : this.store.stepBack())) return;
    this.reload();
    this.build();
    this.notify(true);
  }

  undo() { this.step(false); }
  redo() { this.step(true); }

  // Back to the shared preset in this tab (its overrides dropped: one undo step).
  useShared() {
    if (!this.store.clearOverride(this.tab)) return;
    this.reload();
    this.build();
    this.notify(true);
  }

  updateButtons() {
    this.el("undo").disabled = !this.doc.undo.length;
    this.el("redo").disabled = !this.doc.redo.length;
    this.showOverrides();
  }

  // What each tab overrides, said in the panel for this one and marked on the tab buttons.
  showOverrides() {
    const store = this.store;
    const label = this.tabLabels[this.tab] || this.tab;
    const keys = store.overridden(this.tab);
    this.el("override-list").textContent = keys.length
      ? `${label} overrides ${keys.join(", ")}; the other tabs keep the shared value.`
      : `${label} uses the shared preset.`;
    this.el("override-clear").hidden = !keys.length;
    for (const tab of store.tabs) {
      const button = document.getElementById("tab-" + tab);
      if (!button) continue;
      const own = store.overridden(tab);
      button.dataset.overrides = String(own.length > 0);
      if (own.length) button.title = `overrides ${own.join(", ")}`;
      else button.removeAttribute("title");
    }
  }

  // Undo/redo buttons and keys, the photo settings JSON (the widgets bind their own).
  bindStatic() {
    this.el("undo").addEventListener("click", () => this.undo());
    this.el("redo").addEventListener("click", () => this.redo());
    this.el("override-clear").addEventListener("click", () => this.useShared());
    this.el("edit-local").addEventListener("change", (e) => { this.store.local[this.tab] = e.target.checked; });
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
