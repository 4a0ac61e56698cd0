// The kernel drawing: one spot (the preset's Gaussians, paper Eq. 3) in kernel units, drawn
// client-side from the preset JSON. Angles go from +x toward +y with y downward, as in the
// renders (docs/ARCHITECTURE.md), so the drawing and the texture agree.

import { linearToSrgb } from "./api.js";

const HEAT_SIDE = 96; // the colour image is evaluated at 96² and scaled up: ~150k exp per draw

// Half-width of the drawing in kernel units: every Gaussian to 2.5 σ, and at least one cell.
function extent(preset) {
  let reach = 0.6;
  for (const g of preset.kernel) {
    reach = Math.max(reach, Math.hypot(g.offset[0], g.offset[1]) + 2.5 * Math.max(g.scale[0], g.scale[1]));
  }
  return reach;
}

export function kernelFrame(canvas, preset) {
  const half = extent(preset);
  const side = Math.min(canvas.width, canvas.height);
  const scale = side / (2 * half);
  return {
    half,
    scale,
    toCanvas: (x, y) => [canvas.width / 2 + x * scale, canvas.height / 2 + y * scale],
    toKernel: (px, py) => [(px - canvas.width / 2) / scale, (py - canvas.height / 2) / scale],
  };
}

// Linear albedo of one spot on the background: background + Σ λ_j g_j(q) colour_j.
function heatImage(ctx, preset, half) {
  const image = ctx.createImageData(HEAT_SIDE, HEAT_SIDE);
  const background = preset.background || [0, 0, 0];
  const base = preset.color || [1, 1, 1];
  const terms = preset.kernel.map((g) => {
    const c = Math.cos(g.angle), s = Math.sin(g.angle);
    return { g, c, s, ix: 1 / (g.scale[0] * g.scale[0]), iy: 1 / (g.scale[1] * g.scale[1]), color: g.color || base };
  });
  const step = (2 * half) / HEAT_SIDE;
  for (let row = 0; row < HEAT_SIDE; row++) {
    const y = -half + (row + 0.5) * step;
    for (let col = 0; col < HEAT_SIDE; col++) {
      const x = -half + (col + 0.5) * step;
      let r = background[0], gr = background[1], b = background[2];
      for (const t of terms) {
        const qx = x - t.g.offset[0], qy = y - t.g.offset[1];
        const u = t.c * qx + t.s * qy, v = -t.s * qx + t.c * qy;
        const e = u * u * t.ix + v * v * t.iy;
        if (e > 32) continue;
        const w = t.g.amplitude * Math.exp(-0.5 * e);
        r += w * t.color[0]; gr += w * t.color[1]; b += w * t.color[2];
      }
      const i = 4 * (row * HEAT_SIDE + col);
      image.data[i] = 255 * linearToSrgb(r);
      image.data[i + 1] = 255 * linearToSrgb(gr);
      image.data[i + 2] = 255 * linearToSrgb(b);
      image.data[i + 3] = 255;
    }
  }
  return image;
}

const scratch = document.createElement("canvas");
scratch.width = scratch.height = HEAT_SIDE;

export function drawKernel(canvas, preset, selected) {
  const ctx = canvas.getContext("2d");
  const frame = kernelFrame(canvas, preset);
  scratch.getContext("2d").putImageData(heatImage(scratch.getContext("2d"), preset, frame.half), 0, 0);
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(scratch, 0, 0, canvas.width, canvas.height);

  // One grid cell, for scale.
  const [x0, y0] = frame.toCanvas(-0.5, -0.5);
  ctx.strokeStyle = "rgba(255,255,255,0.25)";
  ctx.setLineDash([4, 4]);
  ctx.strokeRect(x0, y0, frame.scale, frame.scale);
  ctx.setLineDash([]);
  ctx.fillStyle = "rgba(255,255,255,0.45)";
  ctx.font = "10px sans-serif";
  ctx.fillText("1 cell", x0 + 3, y0 + 11);

  preset.kernel.forEach((g, index) => {
    const [cx, cy] = frame.toCanvas(g.offset[0], g.offset[1]);
    ctx.save();
    ctx.translate(cx, cy);
    ctx.rotate(g.angle);
    ctx.strokeStyle = index === selected ? "#e0a040" : "rgba(255,255,255,0.7)";
    ctx.lineWidth = index === selected ? 2 : 1;
    ctx.setLineDash(g.amplitude < 0 ? [3, 3] : []);
    for (const k of [1, 2]) {
      ctx.globalAlpha = k === 1 ? 1 : 0.5;
      ctx.beginPath();
      ctx.ellipse(0, 0, Math.max(0.5, g.scale[0] * frame.scale * k), Math.max(0.5, g.scale[1] * frame.scale * k), 0, 0, 2 * Math.PI);
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
    ctx.beginPath(); // the long axis, so the angle reads at a glance
    ctx.moveTo(0, 0);
    ctx.lineTo(g.scale[0] * frame.scale, 0);
    ctx.stroke();
    ctx.restore();
  });
  return frame;
}
