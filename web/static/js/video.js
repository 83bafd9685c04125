// The annotated camera image: read the MJPEG stream with fetch (so the token can ride in a header),
// split it into JPEGs and draw only the newest one; a slow tab skips frames instead of lagging.

import { authHeaders } from "./api.js";

const encoder = new TextEncoder();
const HEADER_END = encoder.encode("\r\n\r\n");

function indexOf(buffer, pattern, from) {
  outer: for (let i = from; i <= buffer.length - pattern.length; i += 1) {
    for (let j = 0; j < pattern.length; j += 1) if (buffer[i + j] !== pattern[j]) continue outer;
    return i;
  }
  return -1;
}

export class VideoView {
  constructor(canvas, placeholder, fpsLabel) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
    this.placeholder = placeholder;
    this.fpsLabel = fpsLabel;
    this.frames = 0;
    this.pending = null;
    this.decoding = false;
    this.stamps = [];
    this.run();
  }

  async run() {
    for (;;) {
      try {
        await this.stream();
      } catch (error) {
        console.warn("video stream:", error);
      }
      this.placeholder.hidden = false;
      this.placeholder.textContent = "video lost — reconnecting…";
      await new Promise((resolve) => setTimeout(resolve, 1000));
    }
  }

  async stream() {
    const response = await fetch("/api/video.mjpeg", { headers: authHeaders(), cache: "no-store" });
    if (response.status === 401) {
      window.dispatchEvent(new CustomEvent("helideck:token-required"));
      throw new Error("token required");
    }
    if (!response.ok || !response.body) throw new Error(`HTTP ${response.status}`);
    const reader = response.body.getReader();
    let buffer = new Uint8Array(0);
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return;
      const joined = new Uint8Array(buffer.length + value.length);
      joined.set(buffer);
      joined.set(value, buffer.length);
      buffer = joined;
      buffer = this.extract(buffer);
    }
  }

  /** Pull every complete part out of the buffer; return what is left. */
  extract(buffer) {
    let start = 0;
    for (;;) {
      const headerEnd = indexOf(buffer, HEADER_END, start);
      if (headerEnd < 0) break;
      const headers = new TextDecoder().decode(buffer.subarray(start, headerEnd));
      const match = /content-length:\s*(\d+)/i.exec(headers);
      if (!match) { start = headerEnd + 4; continue; }
      const length = Number(match[1]);
      const bodyStart = headerEnd + 4;
      if (buffer.length < bodyStart + length) break;
      this.show(buffer.slice(bodyStart, bodyStart + length));
      start = bodyStart + length;
    }
    return start > 0 ? buffer.slice(start) : buffer;
  }

  show(jpeg) {
    this.pending = jpeg;
    if (!this.decoding) this.decodeLatest();
  }

  async decodeLatest() {
    this.decoding = true;
    while (this.pending) {
      const jpeg = this.pending;
      this.pending = null;
      try {
        const bitmap = await createImageBitmap(new Blob([jpeg], { type: "image/jpeg" }));
        if (this.canvas.width !== bitmap.width || this.canvas.height !== bitmap.height) {
          this.canvas.width = bitmap.width;
          this.canvas.height = bitmap.height;
        }
        this.context.drawImage(bitmap, 0, 0);
        bitmap.close();
        this.frames += 1;
        this.canvas.dataset.frames = String(this.frames);
        this.placeholder.hidden = true;
        this.tick();
      } catch (error) {
        console.warn("bad JPEG frame", error);
      }
    }
    this.decoding = false;
  }

  tick() {
    const now = performance.now();
    this.stamps.push(now);
    while (this.stamps.length && now - this.stamps[0] > 2000) this.stamps.shift();
    if (this.stamps.length > 1) {
      const fps = (this.stamps.length - 1) / ((now - this.stamps[0]) / 1000);
      this.fpsLabel.textContent = `${fps.toFixed(1)} fps`;
      this.canvas.dataset.fps = fps.toFixed(2);
    }
  }
}
