// Talking to the console's REST API and WebSockets, with the bearer token when one is needed.
// The token arrives once in the URL fragment (#token=...), which browsers never send to servers,
// and is kept in sessionStorage so a reload keeps working without leaking it into history.

const TOKEN_KEY = "helideck.token";

function takeTokenFromFragment() {
  const match = /(?:^|[#&])token=([^&]+)/.exec(window.location.hash);
  if (match) {
    sessionStorage.setItem(TOKEN_KEY, decodeURIComponent(match[1]));
    history.replaceState(null, "", window.location.pathname + window.location.search);
  }
  return sessionStorage.getItem(TOKEN_KEY);
}

const token = takeTokenFromFragment();

export function authHeaders() {
  return token ? { Authorization: `Bearer ${token}` } : {};
}

/** URL for things a browser fetches without headers (WebSocket, download links). */
export function withToken(path) {
  return token ? `${path}${path.includes("?") ? "&" : "?"}token=${encodeURIComponent(token)}` : path;
}

export function wsUrl(path) {
  const scheme = window.location.protocol === "https:" ? "wss:" : "ws:";
  return withToken(`${scheme}//${window.location.host}${path}`);
}

export class ApiError extends Error {
  constructor(status, body) {
    const detail = body && body.detail !== undefined && body.detail !== null
      ? (typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail)) : "";
    super(`${body && body.error ? body.error : `HTTP ${status}`}${detail ? `: ${detail}` : ""}`);
    this.status = status;
    this.body = body;
  }
}

export async function request(method, path, body) {
  const init = { method, headers: { ...authHeaders() }, cache: "no-store" };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const response = await fetch(path, init);
  let payload = null;
  try { payload = await response.json(); } catch { payload = null; }
  if (!response.ok) throw new ApiError(response.status, payload);
  return payload;
}

export const api = {
  state: () => request("GET", "/api/state"),
  takeoff: () => request("POST", "/api/takeoff"),
  land: () => request("POST", "/api/land"),
  landing: (planner) => request("POST", "/api/landing", { planner }),
  abort: () => request("POST", "/api/landing/abort"),
  emergency: () => request("POST", "/api/emergency"),
  setpoint: (sp) => request("PUT", "/api/setpoint", sp),
  mode: (mode) => request("PUT", "/api/mode", { mode }),
  panels: () => request("GET", "/api/panels"),
  preflight: () => request("GET", "/api/preflight"),
  request,
  authHeaders,
  withToken,
  wsUrl,
};
