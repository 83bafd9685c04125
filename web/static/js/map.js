// Top-down map in the pad frame: x (the arrow, the ship's bow) up, y left, like a chart of the deck.
// Pad drawn from the configured geometry (GET /api/pad), never from constants in the page.

const TRAIL = 300;

export class MapView {
  constructor(canvas, legend) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
    this.pad = null;
    this.trail = [];
    this.truthTrail = [];
    this.halfSpan = 1.5;
    legend.innerHTML = "";
    for (const [label, colour] of [["fused", "#ffffff"], ["truth", "#3ddc84"], ["set-point", "#3fb5ff"]]) {
      const item = document.createElement("span");
      const sw = document.createElement("span");
      sw.className = "sw";
      sw.style.background = colour;
      item.append(sw, label);
      legend.append(item);
    }
  }

  setPad(pad) { this.pad = pad; }

  push(state) {
    this.state = state;
    const keep = (trail, pose) => {
      if (!pose) return;
      const last = trail[trail.length - 1];
      if (!last || Math.hypot(last.x - pose.x, last.y - pose.y) > 0.01) trail.push({ x: pose.x, y: pose.y });
      if (trail.length > TRAIL) trail.shift();
    };
    keep(this.trail, state.fused);
    keep(this.truthTrail, state.truth);
  }

  draw() {
    const ctx = this.context;
    const { width: w, height: h } = this.canvas;
    const state = this.state;
    ctx.clearRect(0, 0, w, h);
    // Zoom so pad, drone, truth and set-point all fit, easing to avoid jumps.
    let need = this.pad ? this.pad.disc_radius * 1.6 : 1.0;
    for (const p of [state?.fused, state?.truth, state?.setpoint]) if (p) need = Math.max(need, Math.abs(p.x) * 1.2 + 0.3, Math.abs(p.y) * 1.2 + 0.3);
    this.halfSpan += (need - this.halfSpan) * 0.1;
    const scale = Math.min(w, h) / (2 * this.halfSpan);
    // Pad frame → screen: x up, y left.
    const S = (x, y) => [w / 2 - y * scale, h / 2 - x * scale];

    this.grid(ctx, w, h, scale, S);
    if (this.pad) this.drawPad(ctx, S, scale);
    this.drawTrail(ctx, S, this.truthTrail, "rgba(61, 220, 132, 0.5)");
    this.drawTrail(ctx, S, this.trail, "rgba(255, 255, 255, 0.45)");
    if (state?.setpoint) {
      const [sx, sy] = S(state.setpoint.x, state.setpoint.y);
      ctx.strokeStyle = "#3fb5ff"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(sx - 8, sy); ctx.lineTo(sx + 8, sy); ctx.moveTo(sx, sy - 8); ctx.lineTo(sx, sy + 8); ctx.stroke();
    }
    if (state?.truth) this.drawDrone(ctx, S, state.truth, "#3ddc84", false);
    if (state?.fused) this.drawDrone(ctx, S, state.fused, "#ffffff", true);
    ctx.fillStyle = "#7b8a99";
    ctx.font = "11px ui-monospace, monospace";
    ctx.fillText(`${(this.halfSpan * 2).toFixed(1)} m across`, 8, h - 8);
    ctx.fillText("x ↑  y ←", w - 70, h - 8);
  }

  grid(ctx, w, h, scale, S) {
    const step = this.halfSpan > 4 ? 1 : this.halfSpan > 1.5 ? 0.5 : 0.25;
    ctx.strokeStyle = "#14202b"; ctx.lineWidth = 1;
    const n = Math.ceil(this.halfSpan / step) + 1;
    for (let i = -n; i <= n; i += 1) {
      const [gx] = S(0, i * step);
      const [, gy] = S(i * step, 0);
      ctx.beginPath(); ctx.moveTo(gx, 0); ctx.lineTo(gx, h); ctx.moveTo(0, gy); ctx.lineTo(w, gy); ctx.stroke();
    }
  }

  drawPad(ctx, S, scale) {
    const pad = this.pad;
    const [cx, cy] = S(0, 0);
    ctx.fillStyle = "#0e5a2a";
    ctx.beginPath(); ctx.arc(cx, cy, pad.disc_radius * scale, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "#ff9a1a"; ctx.lineWidth = Math.max(1, pad.ring_width * scale);
    ctx.beginPath(); ctx.arc(cx, cy, pad.ring_radius * scale, 0, 2 * Math.PI); ctx.stroke();
    ctx.fillStyle = "#ff9a1a";
    ctx.beginPath();
    for (const [i, [x, y]] of [pad.arrow_apex, pad.arrow_base_left, pad.arrow_base_right].entries()) {
      const [px, py] = S(x, y);
      if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
    }
    ctx.fill();
    ctx.fillStyle = "#f2f2f2";
    const rect = (x0, x1, y0, y1) => {
      const [ax, ay] = S(x1, y1);
      ctx.fillRect(ax, ay, (y1 - y0) * scale, (x1 - x0) * scale);
    };
    const legX = pad.h_leg_length_x / 2;
    for (const side of [1, -1]) {
      const yc = side * pad.h_leg_offset_y;
      rect(-legX, legX, yc - pad.h_leg_width_y / 2, yc + pad.h_leg_width_y / 2);
    }
    rect(-pad.h_bar_width_x / 2, pad.h_bar_width_x / 2, -pad.h_bar_length_y / 2, pad.h_bar_length_y / 2);
  }

  drawTrail(ctx, S, trail, colour) {
    if (trail.length < 2) return;
    ctx.strokeStyle = colour; ctx.lineWidth = 1.5;
    ctx.beginPath();
    trail.forEach((p, i) => { const [x, y] = S(p.x, p.y); if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
    ctx.stroke();
  }

  drawDrone(ctx, S, pose, colour, withStd) {
    const [x, y] = S(pose.x, pose.y);
    const scale = this.canvas.width / (2 * this.halfSpan);
    if (withStd && pose.std) {
      // 2σ ellipse of the horizontal position (axis-aligned: x up, y left on screen).
      ctx.strokeStyle = "rgba(255,255,255,0.35)"; ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.ellipse(x, y, Math.max(2, 2 * pose.std[1] * scale), Math.max(2, 2 * pose.std[0] * scale), 0, 0, 2 * Math.PI);
      ctx.stroke();
    }
    const yaw = ((pose.yaw_deg ?? 0) * Math.PI) / 180;
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(-yaw); // CCW yaw in the pad frame turns the nose to the left on screen
    ctx.fillStyle = colour;
    ctx.strokeStyle = "#0b0f14"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(0, -13); ctx.lineTo(8, 9); ctx.lineTo(0, 5); ctx.lineTo(-8, 9); ctx.closePath();
    ctx.fill(); ctx.stroke();
    ctx.restore();
  }
}
