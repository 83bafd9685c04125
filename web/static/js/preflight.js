// The Preflight tab: the daemon's go/no-go checks (GET /api/preflight) as a table, run again on demand.
// The take-off confirmation runs them too (controls.js) and names the failed ones on a no-go.

import { api } from "./api.js";

function cell(text) {
  const td = document.createElement("td");
  td.textContent = text;
  return td;
}

/** "name: value (limit) — advice" for each failed check of a report. */
export function failedChecks(report) {
  return report.checks.filter((check) => !check.ok).map((check) => `${check.name}: ${check.value} (limit ${check.limit})${check.advice ? ` — ${check.advice}` : ""}`);
}

export class Preflight {
  constructor({ body, verdict, status, button }) {
    this.body = body;
    this.verdict = verdict;
    this.status = status;
    this.button = button;
    this.running = null;
    button.addEventListener("click", () => this.run());
  }

  /** Run the checks (one run at a time: callers share it); the report, or null when the daemon gave none. */
  run() {
    if (!this.running) this.running = this.fetch().finally(() => { this.running = null; });
    return this.running;
  }

  async fetch() {
    this.button.disabled = true;
    this.status.textContent = "running the checks…";
    try {
      const report = await api.preflight();
      this.show(report);
      this.status.textContent = `checked at ${new Date().toLocaleTimeString()}`;
      return report;
    } catch (error) {
      this.status.textContent = error.status === 404 ? "this daemon offers no preflight checks" : `preflight failed: ${error.message}`;
      this.verdict.textContent = "unknown";
      this.verdict.className = "right verdict";
      return null;
    } finally {
      this.button.disabled = false;
    }
  }

  show(report) {
    this.verdict.textContent = report.go ? "GO" : "NO-GO";
    this.verdict.className = `right verdict ${report.go ? "ok" : "bad"}`;
    this.body.replaceChildren(...report.checks.map((check) => {
      const row = document.createElement("tr");
      row.className = check.ok ? "ok" : "failed";
      row.dataset.check = check.name;
      row.append(cell(check.name), cell(check.ok ? "go" : "NO-GO"), cell(check.value), cell(check.limit), cell(check.advice));
      return row;
    }));
  }
}
