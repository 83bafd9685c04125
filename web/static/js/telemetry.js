// The state stream: one WebSocket, reconnected with back-off, fanned out to the page's views.

import { wsUrl } from "./api.js";

export class Telemetry {
  constructor(onState, onStatus) {
    this.onState = onState;
    this.onStatus = onStatus;
    this.updates = 0;
    this.delay = 250;
    this.connect();
  }

  connect() {
    this.onStatus("connecting");
    const socket = new WebSocket(wsUrl("/api/telemetry"));
    socket.onopen = () => { this.delay = 250; this.onStatus("live"); };
    socket.onmessage = (event) => {
      let state;
      try { state = JSON.parse(event.data); } catch { return; }
      this.updates += 1;
      this.onState(state);
    };
    socket.onclose = () => {
      this.onStatus("lost");
      setTimeout(() => this.connect(), this.delay);
      this.delay = Math.min(this.delay * 2, 4000);
    };
    socket.onerror = () => socket.close();
  }
}
