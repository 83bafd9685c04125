// Command buttons with confirmation, and the EMERGENCY button bound to the space bar.
// Emergency never asks: it is sent on the first press, even while a confirmation is open.
// Take-off runs the preflight checks first; on a no-go the confirmation says so and names the failures.

import { api } from "./api.js";
import { failedChecks } from "./preflight.js";

const CONFIRM = {
  takeoff: { title: "Take off?", text: "The drone climbs to its take-off height and hovers.", run: () => api.takeoff() },
  land: { title: "Land here?", text: "The drone descends where it is, not necessarily on the pad.", run: () => api.land() },
  landing: { title: "Land on the pad?", text: "The landing planner takes over the set-point and lands on the pad.", run: (planner) => api.landing(planner) },
  abort: { title: "Abort the landing?", text: "The planner climbs back and hovers; the set-point is held.", run: () => api.abort() },
  setpoint: { title: "Fly to the set-point?", text: "The drone holds this position and yaw in the pad frame.", run: () => api.setpoint(readSetpoint()) },
};

function readSetpoint() {
  const value = (id) => Number(document.getElementById(id).value);
  return { x: value("sp-x"), y: value("sp-y"), z: value("sp-z"), yaw_deg: value("sp-yaw") };
}

export class Controls {
  constructor({ message, dialog, planner, preflight }) {
    this.message = message;
    this.dialog = dialog;
    this.planner = planner;
    this.preflight = preflight;
    this.asked = 0; // which confirmation is open: a late preflight answer must not rewrite a newer one
    this.pendingCommand = null;
    for (const button of document.querySelectorAll("button[data-command]")) {
      button.addEventListener("click", () => this.ask(button.dataset.command));
    }
    document.getElementById("confirm-ok").addEventListener("click", () => this.confirmed());
    document.getElementById("confirm-cancel").addEventListener("click", () => this.dialog.close());
    this.dialog.addEventListener("close", () => { this.pendingCommand = null; this.overlay.hidden = true; });
    // Not showModal(): a modal dialog makes the rest of the page inert, EMERGENCY included.
    this.overlay = document.getElementById("overlay");
    this.overlay.addEventListener("click", () => this.dialog.close());
    window.addEventListener("keydown", (event) => { if (event.key === "Escape" && this.dialog.open) this.dialog.close(); });

    const stop = document.getElementById("btn-emergency");
    stop.addEventListener("click", () => this.emergency());
    // Capture phase: the space bar must not also "click" whatever button has focus.
    window.addEventListener("keydown", (event) => {
      if (event.code !== "Space" && event.key !== " ") return;
      // Only free-text fields keep their spaces; number fields and buttons never need one.
      const target = event.target;
      const typing = target && (target.tagName === "TEXTAREA" || (target.tagName === "INPUT" && ["text", "search", "password"].includes(target.type)));
      if (typing) return;
      event.preventDefault();
      event.stopPropagation();
      if (event.repeat) return;
      stop.classList.add("pressed");
      setTimeout(() => stop.classList.remove("pressed"), 150);
      this.emergency();
    }, { capture: true });
    window.addEventListener("keyup", (event) => {
      if (event.code === "Space" || event.key === " ") { event.preventDefault(); event.stopPropagation(); }
    }, { capture: true });
  }

  ask(command) {
    const spec = CONFIRM[command];
    this.pendingCommand = command;
    const asked = ++this.asked;
    this.dialog.classList.remove("no-go");
    document.getElementById("confirm-title").textContent = spec.title;
    const sp = readSetpoint();
    const extra = command === "landing" ? ` Planner: ${this.planner.value}.`
      : command === "setpoint" ? ` x ${sp.x} m, y ${sp.y} m, z ${sp.z} m, yaw ${sp.yaw_deg}°.` : "";
    document.getElementById("confirm-text").textContent = spec.text + extra;
    const failed = document.getElementById("confirm-failed");
    failed.hidden = true;
    failed.replaceChildren();
    const ok = document.getElementById("confirm-ok");
    ok.textContent = "Confirm";
    ok.disabled = false;
    this.overlay.hidden = false;
    this.dialog.show();
    ok.focus();
    if (command === "takeoff") this.checkBeforeTakeoff(asked, spec.text);
  }

  /** Hold the take-off confirmation until the preflight answers; on a no-go, warn and name the failures. */
  async checkBeforeTakeoff(asked, text) {
    const ok = document.getElementById("confirm-ok");
    const say = (line) => { document.getElementById("confirm-text").textContent = `${text} ${line}`; };
    ok.disabled = true;
    ok.textContent = "Checking…";
    say("Running the preflight checks…");
    const report = await this.preflight.run();
    if (asked !== this.asked || !this.dialog.open) return;
    ok.disabled = false;
    if (report === null) {
      ok.textContent = "Take off";
      say("The preflight checks could not be run (see the Preflight tab).");
    } else if (report.go) {
      ok.textContent = "Take off";
      say(`Preflight: GO (${report.checks.length} checks).`);
    } else {
      const failures = failedChecks(report);
      this.dialog.classList.add("no-go");
      document.getElementById("confirm-title").textContent = "Preflight NO-GO: take off anyway?";
      say(`${failures.length} of ${report.checks.length} preflight checks failed:`);
      const list = document.getElementById("confirm-failed");
      list.replaceChildren(...failures.map((line) => Object.assign(document.createElement("li"), { textContent: line })));
      list.hidden = false;
      ok.textContent = "Take off anyway";
    }
    ok.focus();
  }

  async confirmed() {
    const command = this.pendingCommand;
    this.dialog.close();
    if (!command) return;
    await this.send(command, () => CONFIRM[command].run(this.planner.value));
  }

  async emergency(attempt = 0) {
    if (this.dialog.open) this.dialog.close();
    const ok = await this.send("EMERGENCY", () => api.emergency());
    // The stop must get through: retry a lost or failed request a few times, quickly (not a refusal, 4xx).
    if (!ok && this.lastStatus !== undefined && (this.lastStatus === 0 || this.lastStatus >= 500) && attempt < 10) {
      setTimeout(() => this.emergency(attempt + 1), 150);
    }
  }

  /** Send one command; returns true when accepted. ``lastStatus`` is the HTTP status (0: no answer). */
  async send(label, call) {
    this.say(`${label}…`, "");
    try {
      const result = await call();
      this.lastStatus = 200;
      this.say(`${label}: accepted (mode ${result.mode}, phase ${result.phase})`, "ok");
      return true;
    } catch (error) {
      this.lastStatus = error.status ?? 0;
      this.say(`${label}: ${error.message}`, "error");
      return false;
    }
  }

  say(text, kind) {
    this.message.textContent = text;
    this.message.className = `message ${kind}`;
  }
}
