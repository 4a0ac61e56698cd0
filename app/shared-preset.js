// One working preset for every tab, each tab's own overrides on top of it, and one undo
// history for all of them. The store knows tabs by name only (a tab added later needs no
// change here). A tab's overrides are top-level preset fields it sets for itself: edits made
// there with "this tab only" on go to them, and so does any edit of a field the tab
// already overrides (an edit changes what the tab shows). Every step, shared or not, is one
// entry of the history: undo in one tab reverts an edit made in another.

import { clone } from "./api.js";

const HISTORY = 200;

function same(a, b) {
  return JSON.stringify(a) === JSON.stringify(b);
}

export class SharedPreset {
  constructor(tabs, data, base) {
    this.tabs = [...tabs];
    // overrides[tab] = { fields: {key: value}, removed: [key], base, savedName }: fields
    // set over the shared preset, fields it drops, and the name its preset came from.
    this.state = { shared: clone(data), base: base ?? null, savedName: null, overrides: {} };
    this.undo = [];
    this.redo = [];
    this.local = {}; // tab -> true: the editor's edits in that tab go to its overrides
  }

  override(tab) { return this.state.overrides[tab] || null; }

  // The fields a tab overrides, sorted (dropped fields too).
  overridden(tab) {
    const o = this.override(tab);
    return o ? [...Object.keys(o.fields), ...o.removed].sort() : [];
  }

  // The preset a tab renders: the shared one with the tab's overrides applied.
  effective(tab) {
    const preset = clone(this.state.shared);
    const o = this.override(tab);
    if (o) {
      Object.assign(preset, clone(o.fields));
      for (const key of o.removed) delete preset[key];
    }
    return preset;
  }

  // What the editor edits in a tab: a working copy of its preset, with the history.
  document(tab, selected = 0) {
    const o = this.override(tab);
    const own = o && o.base !== undefined;
    const preset = this.effective(tab);
    return {
      tab, preset, selected: Math.min(selected, Math.max(0, (preset.kernel || []).length - 1)),
      base: own ? o.base : this.state.base,
      savedName: own ? o.savedName : this.state.savedName,
      committed: JSON.stringify(preset), undo: this.undo, redo: this.redo,
    };
  }

  record() {
    this.undo.push(JSON.stringify(this.state));
    if (this.undo.length > HISTORY) this.undo.shift();
    this.redo.length = 0;
  }

  ensureOverride(tab) {
    if (!this.state.overrides[tab]) this.state.overrides[tab] = { fields: {}, removed: [] };
    return this.state.overrides[tab];
  }

  // The fields the document changed since its last step go to the shared preset or to the
  // tab's overrides; one history entry. False when nothing changed.
  commit(doc) {
    const before = JSON.parse(doc.committed);
    const now = doc.preset;
    const keys = [...new Set([...Object.keys(before), ...Object.keys(now)])]
      .filter((key) => !same(before[key], now[key]));
    if (!keys.length) return false;
    this.record();
    const tab = doc.tab;
    for (const key of keys) {
      const o = this.override(tab);
      const mine = this.local[tab] || (o && (key in o.fields || o.removed.includes(key)));
      if (mine) {
        const own = this.ensureOverride(tab);
        own.removed = own.removed.filter((k) => k !== key);
        if (key in now) own.fields[key] = clone(now[key]);
        else {
          delete own.fields[key];
          if (key in this.state.shared) own.removed.push(key);
        }
      } else if (key in now) this.state.shared[key] = clone(now[key]);
      else delete this.state.shared[key];
    }
    return true;
  }

  // A whole new preset (gallery, list, import, reset): the shared one, or with "this tab
  // only" the tab's own. One history entry.
  replace(doc, data, base, savedName = null) {
    this.record();
    const tab = doc.tab;
    if (this.local[tab]) {
      const shared = this.state.shared;
      const removed = Object.keys(shared).filter((key) => !(key in data));
      const fields = {};
      for (const key of Object.keys(data)) if (!same(data[key], shared[key])) fields[key] = clone(data[key]);
      this.state.overrides[tab] = { fields, removed, base: base ?? null, savedName };
    } else {
      this.state.shared = clone(data);
      this.state.base = base ?? null;
      this.state.savedName = savedName;
      // Overrides of fields the new preset has the same value for are no longer overrides.
      const o = this.override(tab);
      if (o) {
        for (const key of Object.keys(o.fields)) if (same(o.fields[key], data[key])) delete o.fields[key];
        if (!Object.keys(o.fields).length && !o.removed.length) delete this.state.overrides[tab];
      }
    }
  }

  // The tab goes back to the shared preset (one history entry).
  clearOverride(tab) {
    if (!this.override(tab)) return false;
    this.record();
    delete this.state.overrides[tab];
    return true;
  }

  step(from, to) {
    if (!from.length) return false;
    to.push(JSON.stringify(this.state));
    this.state = JSON.parse(from.pop());
    return true;
  }

  stepBack() { return this.step(this.undo, this.redo); }
  stepForward() { return this.step(this.redo, this.undo); }
}
