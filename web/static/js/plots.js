// Rolling time plots of x, y, z and yaw for every estimate source, fused and simulator truth.

const WINDOW_S = 30;
const MAX_POINTS = 1500;

export const SERIES_STYLE = {
  fused: { colour: "#ffffff", width: 2.2 },
  baseline: { colour: "#ffb020", width: 1.5 },
  truth: { colour: "#3ddc84", width: 1.5, dash: [5, 4] },
};
const METHOD_COLOURS = ["#3fb5ff", "#c678dd", "#ff6b81", "#56d4dd", "#e5c07b", "#98c379"];

export function styleFor(name) {
  if (SERIES_STYLE[name]) return SERIES_STYLE[name];
  const known = Object.keys(styleFor.methods);
  if (!(name in styleFor.methods)) styleFor.methods[name] = { colour: METHOD_COLOURS[known.length % METHOD_COLOURS.length], width: 1 };
  return styleFor.methods[name];
}
styleFor.methods = {};

export class Plots {
  constructor(canvases, legend) {
    this.canvases = canvases;
    this.legend = legend;
    this.series = new Map(); // name → array of {t, x, y, z, yaw_deg}
    this.legendKey = "";
  }

  push(state) {
    const add = (name, pose) => {
      if (!pose) return;
      if (!this.series.has(name)) this.series.set(name, []);
      const points = this.series.get(name);
      const last = points[points.length - 1];
      if (last && last.t === pose.t) return; // the same estimate seen again
      points.push({ t: pose.t, x: pose.x, y: pose.y, z: pose.z, yaw_deg: pose.yaw_deg });
      while (points.length > MAX_POINTS || (points.length && points[0].t < state.t - WINDOW_S)) points.shift();
    };
    add("fused", state.fused);
    add("baseline", state.baseline);
    for (const [method, pose] of Object.entries(state.vision || {})) add(method, pose);
    add("truth", state.truth);
    this.now = state.t;
    this.updateLegend();
  }

  updateLegend() {
    const names = [...this.series.keys()];
    const key = names.join(",");
    if (key === this.legendKey) return;
    this.legendKey = key;
    this.legend.replaceChildren(...names.map((name) => {
      const item = document.createElement("span");
      const swatch = document.createElement("span");
      swatch.className = "sw";
      swatch.style.background = styleFor(name).colour;
      item.append(swatch, name);
      return item;
    }));
  }

  draw() {
    for (const canvas of this.canvases) this.drawOne(canvas, canvas.dataset.axis, canvas.dataset.unit);
  }

  drawOne(canvas, axis, unit) {
    const ctx = canvas.getContext("2d");
    const { width: w, height: h } = canvas;
    ctx.clearRect(0, 0, w, h);
    const t1 = this.now ?? 0;
    const t0 = t1 - WINDOW_S;
    let lo = Infinity;
    let hi = -Infinity;
    for (const points of this.series.values()) {
      for (const p of points) {
        const v = p[axis];
        if (p.t >= t0 && Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
      }
    }
    if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
    const pad = Math.max((hi - lo) * 0.12, axis === "yaw_deg" ? 2 : 0.05);
    lo -= pad; hi += pad;
    const left = 44;
    const X = (t) => left + ((t - t0) / WINDOW_S) * (w - left - 6);
    const Y = (v) => h - 16 - ((v - lo) / (hi - lo)) * (h - 30);

    ctx.font = "11px ui-monospace, monospace";
    ctx.fillStyle = "#7b8a99";
    ctx.strokeStyle = "#1c2733";
    ctx.lineWidth = 1;
    for (let i = 0; i <= 4; i += 1) {
      const v = lo + ((hi - lo) * i) / 4;
      ctx.beginPath(); ctx.moveTo(left, Y(v)); ctx.lineTo(w - 6, Y(v)); ctx.stroke();
      ctx.fillText(v.toFixed(axis === "yaw_deg" ? 0 : 2), 4, Y(v) + 4);
    }
    ctx.fillStyle = "#d8e1ea";
    ctx.fillText(`${axis.replace("_deg", "")} [${unit}]`, left + 6, 13);

    for (const [name, points] of this.series) {
      const style = styleFor(name);
      ctx.strokeStyle = style.colour;
      ctx.lineWidth = style.width;
      ctx.setLineDash(style.dash || []);
      ctx.beginPath();
      let pen = false;
      for (const p of points) {
        const v = p[axis];
        if (p.t < t0 || !Number.isFinite(v)) { pen = false; continue; }
        if (pen) ctx.lineTo(X(p.t), Y(v)); else ctx.moveTo(X(p.t), Y(v));
        pen = true;
      }
      ctx.stroke();
    }
    ctx.setLineDash([]);
  }
}
