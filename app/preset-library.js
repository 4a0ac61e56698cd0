// The preset editor's library: the preset list (bundled and saved in this browser), the
// thumbnail gallery, reset, save/forget in localStorage, and import/export as JSON files.

import { clone, download, postJSON, showError } from "./api.js";

const SAVED_KEY = "stylize.saved.v1";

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

export class PresetLibrary {
  constructor(editor) {
    this.editor = editor;
    this.bind();
  }

  // The list and the gallery for the current document's tab (its filter).
  refresh() {
    const editor = this.editor;
    const select = editor.el("preset-select");
    select.innerHTML = "";
    const bundled = document.createElement("optgroup");
    bundled.label = "bundled";
    for (const p of editor.presets.filter((p) => editor.filter(p))) {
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

    const gallery = editor.el("gallery");
    gallery.innerHTML = "";
    for (const p of editor.presets.filter((p) => editor.filter(p))) {
      const button = document.createElement("button");
      button.title = p.description || p.name;
      button.dataset.preset = p.name;
      const img = document.createElement("img");
      img.src = p.thumbnail;
      img.alt = ""; // the label below names the tile
      img.loading = "lazy";
      const label = document.createElement("span");
      label.textContent = p.name;
      button.append(img, label);
      button.addEventListener("click", () => this.loadBundled(p.name));
      gallery.append(button);
    }
  }

  syncSelect() {
    const editor = this.editor;
    const select = editor.el("preset-select");
    const base = editor.doc.base;
    const value = base ? "b:" + base : (editor.doc.savedName ? "s:" + editor.doc.savedName : "");
    select.value = value;
    if (select.value !== value) select.value = "";
    for (const b of editor.el("gallery").querySelectorAll("button")) {
      b.classList.toggle("active", b.dataset.preset === base);
    }
    const description = editor.preset.description || "";
    editor.el("preset-description").textContent = description;
  }

  // The list shows "(edited)" once the preset differs from its last undo step.
  markEdited() {
    const editor = this.editor;
    if (JSON.stringify(editor.preset) !== editor.doc.committed) editor.el("preset-select").value = "";
  }

  loadBundled(name) {
    const entry = this.editor.presets.find((p) => p.name === name);
    if (!entry) return;
    this.editor.doc.savedName = null;
    this.editor.replace(entry.data, name);
  }

  bind() {
    const editor = this.editor;
    editor.el("preset-select").addEventListener("change", (e) => {
      const value = e.target.value;
      if (value.startsWith("b:")) this.loadBundled(value.slice(2));
      else if (value.startsWith("s:")) {
        const saved = loadSaved()[value.slice(2)];
        if (saved) { editor.doc.savedName = value.slice(2); editor.replace(saved.data, saved.base || null); }
      }
    });
    editor.el("reset").addEventListener("click", () => {
      if (editor.doc.base) this.loadBundled(editor.doc.base);
    });
    editor.el("save").addEventListener("click", () => {
      const name = editor.el("save-name").value.trim() || editor.preset.name || "my preset";
      const saved = loadSaved();
      saved[name] = { data: clone(editor.preset), base: editor.doc.base };
      storeSaved(saved);
      editor.doc.savedName = name;
      this.refresh();
      editor.el("preset-select").value = "s:" + name;
    });
    editor.el("delete-saved").addEventListener("click", () => {
      const value = editor.el("preset-select").value;
      if (!value.startsWith("s:")) { showError("select a saved preset to forget"); return; }
      const saved = loadSaved();
      delete saved[value.slice(2)];
      storeSaved(saved);
      editor.doc.savedName = null;
      this.refresh();
    });
    editor.el("export").addEventListener("click", () => {
      const blob = new Blob([JSON.stringify(editor.preset, null, 2) + "\n"], { type: "application/json" });
      download(blob, (editor.preset.name || "preset").replace(/[^\w-]+/g, "_") + ".json");
    });
    editor.el("import").addEventListener("change", async (e) => {
      const file = e.target.files[0];
      e.target.value = "";
      if (!file) return;
      try {
        const data = JSON.parse(await file.text());
        // The server checks every field and range, so an import is never half-valid.
        const response = await postJSON("/api/presets/validate", data);
        const checked = (await response.json()).preset;
        editor.doc.savedName = null;
        editor.replace(checked, null);
      } catch (err) {
        showError(`import ${file.name}: ${err.message}`);
      }
    });
  }
}
