// Wires the console: telemetry → HUD, numbers, plots, map; video; commands; extra panels.
// DOM text updates on each message; canvases redraw once per animation frame.

import { api, withToken } from "./api.js";
import { Controls } from "./controls.js";
import { Hud } from "./hud.js";
import { padLock } from "./lock.js";
import { MapView } from "./map.js";
import { loadPanels, wireTabs } from "./panels.js";
import { Plots, styleFor } from "./plots.js";
import { Preflight } from "./preflight.js";
import { Telemetry } from "./telemetry.js";
import { VideoView } from "./video.js";

const $ = (id) => document.getElementById(id);
const fixed = (v, d = 2) => (Number.isFinite(v) ? v.toFixed(d) : "—");

function setChip(id, text, level) {
  const value = $(id);
  value.textContent = text;
  const chip = value.closest(".chip");
  chip.classList.remove("ok", "warn", "bad");
  if (level) chip.classList.add(level);
}

const hud = new Hud($("hud"));
const plots = new Plots([...document.querySelectorAll("canvas.plot")], $("plot-legend"));
const map = new MapView($("map"), $("map-legend"));
new VideoView($("video"), $("no-video"), $("video-fps"));
const preflight = new Preflight({ body: $("preflight-body"), verdict: $("preflight-go"), status: $("preflight-status"), button: $("btn-preflight") });
new Controls({ message: $("message"), dialog: $("confirm"), planner: $("planner"), preflight });
wireTabs($("tabs"));
loadPanels($("tabs"));
api.request("GET", "/api/pad").then((pad) => map.setPad(pad)).catch(() => {});

// Off loopback the console needs its token (printed by `helideck run`); say so instead of staying blank.
window.addEventListener("helideck:token-required", () => {
  const warnings = $("warnings");
  warnings.hidden = false;
  warnings.textContent = "This console needs its access token: open it as http://<host>:<port>/#token=<token> (helideck run prints it).";
  setChip("ws-status", "no token", "bad");
});

let latest = null;
let dirty = false;

function poseRow(name, pose, cls) {
  const row = document.createElement("tr");
  if (cls) row.className = cls;
  const std = pose.std ? pose.std.slice(0, 3).map((s) => (s * 1000).toFixed(0)).join("/") : "—";
  // A frame that showed the yaw only modulo 180° (or no yaw) says so, rather than a position it does not have.
  let yaw = fixed(pose.yaw_deg, 1);
  let label = name;
  if (pose.kind === "ambiguous") {
    row.classList.add("ambiguous");
    label += " ±180°";
    yaw = (pose.hypotheses_yaw_deg || []).map((v) => fixed(v, 0)).join(" | ") + " ?";
  } else if (pose.kind === "relative") {
    row.classList.add("ambiguous");
    label += " no yaw";
  }
  const cells = [label, fixed(pose.x, 3), fixed(pose.y, 3), fixed(pose.z, 3), yaw, std, fixed(pose.age_s, 2)];
  for (const [i, text] of cells.entries()) {
    const cell = document.createElement("td");
    cell.textContent = text;
    if (i === 0) {
      const sw = document.createElement("span");
      sw.className = "sw";
      sw.style.background = styleFor(name).colour;
      cell.prepend(sw);
    }
    row.append(cell);
  }
  return row;
}

function render(state) {
  const link = state.link;
  const linkText = link.connected ? `${link.simulated ? "SIM" : "DRONE"} ${fixed(link.navdata_hz, 0)} Hz` : "LOST";
  setChip("link", linkText, link.connected ? (link.navdata_age_s !== null && link.navdata_age_s > 0.5 ? "warn" : "ok") : "bad");
  setChip("mode", state.mode, state.mode === "EMERGENCY" ? "bad" : state.mode === "AUTOLAND" ? "warn" : "ok");
  $("phase").textContent = state.phase;
  const battery = state.battery_percent;
  setChip("battery", Number.isFinite(battery) ? `${battery.toFixed(0)} %` : "—", battery === null ? null : battery < 20 ? "bad" : battery < 35 ? "warn" : "ok");
  $("altitude").textContent = Number.isFinite(state.altitude_m) ? `${state.altitude_m.toFixed(2)} m` : "—";
  const pad = state.gamepad;
  setChip("gamepad", pad.connected ? (pad.name || "connected") : "none", pad.connected ? "ok" : null);
  const verdict = state.preflight;
  setChip("preflight-verdict", verdict ? (verdict.go ? "GO" : "NO-GO") : "not run", verdict ? (verdict.go ? "ok" : "bad") : null);
  const rec = state.recording;
  const recLink = $("recording");
  $("rec-chip").classList.toggle("active", rec.active);
  recLink.textContent = rec.active ? `${(rec.bytes / 1e6).toFixed(1)} MB · download` : rec.path ? "download" : "off";
  recLink.href = rec.path ? withToken("/api/recording") : "#";
  document.body.classList.toggle("in-emergency", state.mode === "EMERGENCY");

  const warnings = $("warnings");
  warnings.hidden = !state.warnings.length;
  warnings.textContent = state.warnings.join(" · ");

  const rows = [];
  if (state.fused) rows.push(poseRow("fused", state.fused, "fused"));
  if (state.baseline) rows.push(poseRow("baseline", state.baseline));
  for (const [method, pose] of Object.entries(state.vision)) rows.push(poseRow(method, pose));
  if (state.truth) rows.push(poseRow("truth", state.truth, "truth"));
  $("numbers-body").replaceChildren(...rows);

  const att = state.attitude_deg;
  $("attitude").textContent = att ? `r ${fixed(att[0], 1)}° p ${fixed(att[1], 1)}° y ${fixed(att[2], 1)}°` : "—";
  const vel = state.navdata ? state.navdata.velocity : null;
  $("velocity").textContent = vel ? vel.map((v) => fixed(v, 2)).join(" ") + " m/s" : "—";
  const sp = state.setpoint;
  $("setpoint").textContent = sp ? `${fixed(sp.x)} ${fixed(sp.y)} ${fixed(sp.z)} m ${fixed(sp.yaw_deg, 0)}°` : "—";
  const vw = state.vision_worker;
  $("vision-worker").textContent = `${vw.alive ? vw.pipeline : "DOWN"} ${fixed(vw.fps, 1)} fps ${vw.latency_ms === null ? "" : fixed(vw.latency_ms, 0) + " ms"}`;
  const r = state.rates;
  $("rates").textContent = `ctl ${fixed(r.control_hz, 0)} est ${fixed(r.estimate_hz, 0)} vid ${fixed(r.video_fps, 0)} Hz`;

  const list = $("transitions");
  const items = state.transitions.slice(-6).reverse().map((tr) => {
    const li = document.createElement("li");
    const target = document.createElement("b");
    target.textContent = `${tr.source} → ${tr.target}`;
    li.append(`${tr.kind} `, target, ` ${tr.reason}`);
    return li;
  });
  list.replaceChildren(...items);
}

const telemetry = new Telemetry(
  (state) => {
    latest = state;
    dirty = true;
    plots.push(state);
    map.push(state);
    const counter = $("telemetry-count");
    counter.textContent = String(telemetry.updates);
    counter.dataset.updates = String(telemetry.updates);
  },
  (status) => setChip("ws-status", status, status === "live" ? "ok" : status === "lost" ? "bad" : "warn"),
);

// Redraw rates are what an eye needs, not what the telemetry offers: the console often shares a
// laptop's CPU with the daemon, and a software-rendered page is not free.
const HUD_PERIOD_MS = 66;   // ~15 Hz
const TEXT_PERIOD_MS = 100; // 10 Hz: status, table, map
const PLOT_PERIOD_MS = 200; // 5 Hz: 30 s plots
const last = { hud: 0, text: 0, plot: 0 };

function due(name, period, now) {
  if (now - last[name] < period) return false;
  last[name] = now;
  return true;
}

function frame(now) {
  if (dirty && latest) {
    try {
      if (due("hud", HUD_PERIOD_MS, now)) {
        // One lock, computed once per drawing, for the HUD and the PAD chip: they cannot disagree.
        const lock = padLock(latest);
        hud.draw(latest, lock);
        setChip("pad-lock", lock.text, lock.locked ? "ok" : "warn");
      }
      if (due("text", TEXT_PERIOD_MS, now)) {
        dirty = false;
        render(latest);
        map.draw();
      }
      if (due("plot", PLOT_PERIOD_MS, now)) plots.draw();
    } catch (error) {
      console.error("render:", error);
    }
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);
