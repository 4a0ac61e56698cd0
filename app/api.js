// Shared helpers: talking to the server, showing errors and status, colour conversions.

export const clientId = (crypto.randomUUID ? crypto.randomUUID()
  : String(Math.random()).slice(2)).slice(0, 32);

const errorBox = document.getElementById("error");
const errorText = document.getElementById("error-text");

// Every failure ends up here: the page shows it and stays usable. The message stays until
// dismissed: one that vanished by itself could go unread.
export function showError(message) {
  errorText.textContent = String(message);
  errorBox.hidden = false;
}

export function clearError() {
  errorBox.hidden = true;
}

document.getElementById("error-close").addEventListener("click", clearError);

// A readout of a number: a few significant digits, and no rounding noise (-1.11e-16 is 0).
export function readout(value, digits = 3) {
  if (!isFinite(value)) return String(value);
  if (Math.abs(value) < 1e-9) return "0";
  return String(+value.toPrecision(digits));
}

// Actions that may take long say so, but only past BUSY_MS: a flash on every quick one
// would be noise. ``busy(element)`` returns the function that ends the busy state.
export const BUSY_MS = 300;

export function busy(element) {
  const timer = setTimeout(() => {
    element.hidden = false;
    element.setAttribute("aria-busy", "true");
    element.dataset.busy = "true";
  }, BUSY_MS);
  return () => {
    clearTimeout(timer);
    element.removeAttribute("aria-busy");
    delete element.dataset.busy;
  };
}

// A render time: tenths only where they are a visible share of it.
export function msText(ms) {
  return `${ms >= 100 ? ms.toFixed(0) : ms.toFixed(1)} ms`;
}

export function setStatus(id, text, cls) {
  const el = document.getElementById(id);
  el.textContent = text;
  if (cls !== undefined) el.className = "pill " + cls;
}

// The server answers every error with JSON {"error": "..."}; anything else is a network error.
async function errorOf(response) {
  try {
    const body = await response.json();
    if (body && body.error) return body.error;
  } catch (_) { /* not JSON: fall through */ }
  return `${response.status} ${response.statusText}`;
}

export class HttpError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}

export async function getJSON(url) {
  const response = await fetch(url);
  if (!response.ok) throw new HttpError(response.status, await errorOf(response));
  return response.json();
}

export async function postJSON(url, body, headers = {}) {
  const response = await fetch(url, {
    method: "POST",
    headers: { "Content-Type": "application/json", ...headers },
    body: JSON.stringify(body),
  });
  if (!response.ok) throw new HttpError(response.status, await errorOf(response));
  return response;
}

export async function postForm(url, form, headers = {}) {
  const response = await fetch(url, { method: "POST", body: form, headers });
  if (!response.ok) throw new HttpError(response.status, await errorOf(response));
  return response;
}

// A file picked with `input` or dropped on `stage` goes to `open` (a promise; its failure is
// shown as an error). The input is cleared so that picking the same file again is a change.
export function openFilesFrom(input, stage, open) {
  const take = (file) => { if (file) open(file).catch((err) => showError(err.message)); };
  input.addEventListener("change", (e) => {
    const file = e.target.files[0];
    e.target.value = "";
    take(file);
  });
  stage.addEventListener("dragover", (e) => { e.preventDefault(); stage.classList.add("dragging"); });
  stage.addEventListener("dragleave", () => stage.classList.remove("dragging"));
  stage.addEventListener("drop", (e) => {
    e.preventDefault();
    stage.classList.remove("dragging");
    take(e.dataTransfer.files[0]);
  });
}

export function download(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

// IEC 61966-2-1: presets hold linear RGB, colour pickers speak sRGB hex.
export function linearToSrgb(x) {
  const c = Math.min(1, Math.max(0, x));
  return c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
}

export function srgbToLinear(x) {
  return x <= 0.04045 ? x / 12.92 : Math.pow((x + 0.055) / 1.055, 2.4);
}

export function linearToHex(rgb) {
  return "#" + rgb.map((v) => Math.round(linearToSrgb(v) * 255).toString(16).padStart(2, "0")).join("");
}

export function hexToLinear(hex) {
  const n = parseInt(hex.slice(1), 16);
  return [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((v) => +srgbToLinear(v / 255).toFixed(4));
}

// (w, h) scaled down, keeping the aspect, to at most maxPixels: the server's frame limit.
export function fitPixels(w, h, maxPixels) {
  if (w * h <= maxPixels) return [w, h];
  const k = Math.sqrt(maxPixels / (w * h));
  return [Math.floor(w * k), Math.floor(h * k)];
}

export function clone(value) {
  return JSON.parse(JSON.stringify(value));
}
