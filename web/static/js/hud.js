// Head-up display over the video: attitude horizon, heading, altitude and vision lock.
// Drawn in the browser from telemetry, so the daemon only annotates what vision saw.

const GREEN = "rgba(90, 255, 160, 0.95)";
const DIM = "rgba(90, 255, 160, 0.55)";
const AMBER = "rgba(255, 176, 32, 0.95)";
const PX_PER_DEG = 5; // pitch ladder spacing

function fmt(value, digits = 2) {
  return Number.isFinite(value) ? value.toFixed(digits) : "—";
}

export class Hud {
  constructor(canvas) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
  }

  /** ``lock``: the pad lock to show (lock.js), shared with the status chip drawn at the same moment. */
  draw(state, lock) {
    const ctx = this.context;
    const { width: w, height: h } = this.canvas;
    ctx.clearRect(0, 0, w, h);
    ctx.save();
    ctx.strokeStyle = GREEN;
    ctx.fillStyle = GREEN;
    ctx.lineWidth = 2;
    ctx.font = "600 14px ui-monospace, 'DejaVu Sans Mono', monospace";
    // No shadowBlur: in a software-rendered browser it costs more than the whole rest of the HUD.
    ctx.save();
    ctx.fillStyle = "rgba(0, 0, 0, 0.35)";
    ctx.fillRect(6, h / 2 - 28, 132, 66);
    ctx.fillRect(w - 160, h / 2 - 28, 154, 66);
    ctx.restore();

    const [rollDeg, pitchDeg, yawDeg] = state.attitude_deg || [NaN, NaN, NaN];
    this.horizon(ctx, w, h, rollDeg, pitchDeg);
    this.heading(ctx, w, yawDeg);

    // Altitude (navdata ultrasound) and fused height, right edge.
    ctx.textAlign = "right";
    const fused = state.fused;
    ctx.fillText(`ALT ${fmt(state.altitude_m)} m`, w - 12, h / 2 - 10);
    ctx.fillText(`Z   ${fmt(fused ? fused.z : NaN)} m`, w - 12, h / 2 + 10);
    const vz = state.navdata ? state.navdata.velocity[2] : NaN;
    ctx.fillText(`VZ  ${fmt(vz)} m/s`, w - 12, h / 2 + 30);

    // Left edge: battery, mode, phase.
    ctx.textAlign = "left";
    ctx.fillText(`BAT ${fmt(state.battery_percent, 0)} %`, 12, h / 2 - 10);
    ctx.fillText(`${state.mode}`, 12, h / 2 + 10);
    ctx.fillText(`${state.phase}`, 12, h / 2 + 30);

    // Top left: the vision lock, from the same definition as the PAD chip (the vision caption owns the bottom).
    ctx.textAlign = "left";
    ctx.fillStyle = lock.locked ? GREEN : AMBER;
    ctx.fillText(`PAD ${lock.text}`, 12, 26);
    this.canvas.dataset.lock = lock.text; // what was drawn, for anyone comparing views (the browser tests)
    ctx.restore();
  }

  horizon(ctx, w, h, rollDeg, pitchDeg) {
    if (!Number.isFinite(rollDeg) || !Number.isFinite(pitchDeg)) return;
    ctx.save();
    ctx.translate(w / 2, h / 2);
    // Positive roll lowers the right side (FLU): the horizon tilts the other way.
    ctx.rotate((-rollDeg * Math.PI) / 180);
    const offset = pitchDeg * PX_PER_DEG; // nose down → horizon moves up
    ctx.strokeStyle = DIM;
    ctx.beginPath();
    ctx.moveTo(-w * 0.3, -offset); ctx.lineTo(-40, -offset);
    ctx.moveTo(40, -offset); ctx.lineTo(w * 0.3, -offset);
    ctx.stroke();
    ctx.lineWidth = 1;
    ctx.font = "11px ui-monospace, monospace";
    for (const step of [-20, -10, 10, 20]) {
      const y = -offset - step * PX_PER_DEG;
      ctx.beginPath();
      ctx.moveTo(-30, y); ctx.lineTo(30, y);
      ctx.stroke();
      ctx.fillStyle = DIM;
      ctx.fillText(String(step), 34, y + 4);
    }
    ctx.restore();
    // Fixed aircraft symbol.
    ctx.beginPath();
    ctx.moveTo(w / 2 - 28, h / 2); ctx.lineTo(w / 2 - 8, h / 2); ctx.lineTo(w / 2, h / 2 + 8);
    ctx.lineTo(w / 2 + 8, h / 2); ctx.lineTo(w / 2 + 28, h / 2);
    ctx.stroke();
  }

  heading(ctx, w, yawDeg) {
    if (!Number.isFinite(yawDeg)) return;
    ctx.save();
    ctx.textAlign = "center";
    ctx.lineWidth = 1;
    const span = 60;
    const scale = (w * 0.5) / span;
    for (let d = Math.ceil((yawDeg - span / 2) / 10) * 10; d <= yawDeg + span / 2; d += 10) {
      const x = w / 2 + (d - yawDeg) * scale;
      ctx.beginPath();
      ctx.moveTo(x, 14); ctx.lineTo(x, d % 30 === 0 ? 26 : 21);
      ctx.stroke();
      if (d % 30 === 0) ctx.fillText(String(((d % 360) + 540) % 360 - 180), x, 42);
    }
    ctx.textAlign = "right";
    ctx.fillText(`YAW ${yawDeg.toFixed(1)}°`, w - 12, 26);
    ctx.restore();
  }
}
