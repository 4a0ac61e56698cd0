// Start-up: ask the server what it offers, build the tabs it supports, open on a result.

import { getJSON, showError } from "./api.js";
import { Editor } from "./editor.js";
import { PhotoTab } from "./photo.js";
import { LiveTab, MeshTab } from "./scene.js";
import { ServerInfo } from "./server-info.js";
import { SharedPreset } from "./shared-preset.js";
import { Stream } from "./stream.js";
import { TextureTab } from "./texture.js";
import { VideoTab } from "./video.js";

const DEFAULT_TEXTURE = "hive";
const DEFAULT_PHOTO = "painterly";
const DEFAULT_LIVE = "stipple";

const serverInfo = new ServerInfo();

// File pickers are buttons (keyboard and screen readers reach them) that open a hidden input.
for (const button of document.querySelectorAll("button[data-opens]")) {
  button.addEventListener("click", () => document.getElementById(button.dataset.opens).click());
}

async function start() {
  const [health, presets, samples] = await Promise.all([
    getJSON("/healthz"), getJSON("/api/presets"), getJSON("/api/samples"),
  ]);
  serverInfo.show(health);
  if (health.gl_error) showError(`the server has no OpenGL: ${health.gl_error}`);
  if (!presets.length) throw new Error("the server has no presets");

  const editor = new Editor(presets);
  const byName = (name) => presets.find((p) => p.name === name);
  const photoPresets = presets.filter((p) => p.kind === "photo");
  const tabs = {};

  const stream = new Stream({
    // Frames say which kind of request they answer; each kind belongs to one tab.
    onFrame: (header, bitmap) => {
      const tab = tabs[header.kind];
      if (tab) tab.view.onFrame(header, bitmap); else bitmap.close();
    },
    onError: (message) => {
      showError(message.error);
      if (tabs.live) tabs.live.view.onError();
      if (tabs.mesh) tabs.mesh.view.idle();
    },
  });
  const texturePreset = byName(DEFAULT_TEXTURE) || presets[0];
  tabs.texture = {
    view: new TextureTab({ editor, stream, limits: health.limits }),
    preset: texturePreset,
    // Photo presets render as textures too, but their gallery pictures are photos: listed
    // in the photo tab only, unless there is no photo tab.
    filter: health.features.photo ? (p) => p.kind !== "photo" : () => true,
  };
  // A tab is offered only when the server has its feature: no dead buttons. Any preset
  // stylizes a photo; the gallery shows the ones made for photos when there are some.
  if (health.features.photo) {
    const photoPreset = byName(DEFAULT_PHOTO) || photoPresets[0] || texturePreset;
    tabs.photo = {
      view: new PhotoTab({ editor, samples, limits: health.limits }),
      preset: photoPreset,
      filter: photoPresets.length ? (p) => p.kind === "photo" : () => true,
    };
    document.getElementById("tab-photo").hidden = false;
  }

  if (health.features.mesh) {
    tabs.mesh = {
      view: new MeshTab({ editor, stream, limits: health.limits }),
      preset: texturePreset,
      filter: tabs.texture.filter,
    };
    document.getElementById("tab-mesh").hidden = false;
  }
  if (health.features.live) {
    const livePreset = byName(DEFAULT_LIVE) || photoPresets[0] || texturePreset;
    tabs.live = {
      view: new LiveTab({ editor, stream, limits: health.limits }),
      preset: livePreset,
      filter: photoPresets.length ? (p) => p.kind === "photo" : () => true,
    };
    document.getElementById("tab-live").hidden = false;
  }

  if (health.features.video) {
    tabs.video = {
      view: new VideoTab({ editor, limits: health.limits }),
      preset: byName(DEFAULT_PHOTO) || photoPresets[0] || texturePreset,
      filter: photoPresets.length ? (p) => p.kind === "photo" : () => true,
    };
    document.getElementById("tab-video").hidden = false;
  }

  // The address names the tab and optionally a bundled preset: #texture, #photo/stipple.
  const [wantedTab, wantedPreset] = location.hash.slice(1).split("/");
  const linked = wantedPreset && byName(decodeURIComponent(wantedPreset));
  const first = tabs[wantedTab] ? wantedTab : (tabs.photo ? "photo" : "texture");
  // One working preset for every tab: it starts as the opening tab's (or the linked one).
  const start = first === wantedTab && linked && tabs[first].filter(linked) ? linked : tabs[first].preset;
  const labels = {};
  for (const name of Object.keys(tabs)) labels[name] = document.getElementById("tab-" + name).textContent.trim();
  editor.useStore(new SharedPreset(Object.keys(tabs), start.data, start.name), labels);

  let current = null;
  const select = (name) => {
    if (!tabs[name] || name === current) return;
    if (current) tabs[current].view.deactivate();
    current = name;
    for (const button of document.querySelectorAll("#tabs button")) {
      const selected = button.dataset.tab === name;
      button.setAttribute("aria-selected", String(selected));
      // Roving tabindex: Tab reaches the selected tab only, the arrow keys the others.
      button.tabIndex = selected ? 0 : -1;
    }
    // A frame rate means something only where frames stream: not for single photo results.
    document.getElementById("status-fps").hidden = name === "photo" || name === "video";
    for (const view of document.querySelectorAll(".view")) view.hidden = view.dataset.view !== name;
    editor.show(name, tabs[name].filter);
    tabs[name].view.activate();
    document.body.dataset.tab = name;
    if (location.hash.split("/")[0] !== "#" + name) history.replaceState(null, "", "#" + name);
  };
  editor.onChange((doc, final) => {
    if (current && doc.tab === current) tabs[current].view.presetChanged(final);
  });
  const tabButtons = () => [...document.querySelectorAll("#tabs button")].filter((b) => !b.hidden);
  for (const button of document.querySelectorAll("#tabs button")) {
    button.addEventListener("click", () => select(button.dataset.tab));
    // The tab list's keys (WAI-ARIA tabs pattern, automatic activation).
    button.addEventListener("keydown", (e) => {
      const list = tabButtons();
      const i = list.indexOf(button);
      const next = { ArrowRight: i + 1, ArrowDown: i + 1, ArrowLeft: i - 1, ArrowUp: i - 1,
        Home: 0, End: list.length - 1 }[e.key];
      if (next === undefined) return;
      e.preventDefault();
      const target = list[(next + list.length) % list.length];
      select(target.dataset.tab);
      target.focus();
    });
  }
  // The skip link moves the focus to the preview of the tab on show (the editor panel comes
  // first in the page's order); the address keeps naming the tab.
  document.getElementById("skip-link").addEventListener("click", (e) => {
    e.preventDefault();
    if (current) document.getElementById("view-" + current).focus();
  });
  window.addEventListener("hashchange", () => select(location.hash.slice(1).split("/")[0]));
  select(first);
  document.body.dataset.ready = "true";
}

window.addEventListener("error", (e) => showError(e.message));
window.addEventListener("unhandledrejection", (e) => showError(e.reason && e.reason.message || e.reason));
start().catch((err) => {
  showError(`cannot start: ${err.message}`);
  document.body.dataset.ready = "error";
});
