// The HTTP API of spec §5, as the page uses it: JSON in and out, the error shape
// {"error": {"code", "message", "fields": [{"path", "message"}]}} turned into ApiError, and
// the bearer token (kept in localStorage) on every request that changes something and on
// the live WebSocket URL.

const TOKEN_KEY = "sealdem.token";

export function token() {
  try {
    return localStorage.getItem(TOKEN_KEY) || "";
  } catch {
    return "";
  }
}

export function setToken(value) {
  try {
    if (value) localStorage.setItem(TOKEN_KEY, value);
    else localStorage.removeItem(TOKEN_KEY);
  } catch {
    // Storage refused (private mode): the token lasts for this page only.
  }
  memoryToken = value;
}

let memoryToken = null;

function currentToken() {
  return memoryToken ?? token();
}

export class ApiError extends Error {
  constructor(status, code, message, fields) {
    super(message);
    this.status = status;
    this.code = code;
    this.fields = fields || [];
  }
}

/** Listeners told about a 401, so the page can ask for a token. */
const unauthorizedListeners = [];
export function onUnauthorized(f) {
  unauthorizedListeners.push(f);
}

async function request(method, path, body) {
  const headers = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const t = currentToken();
  if (t && method !== "GET") headers.Authorization = `Bearer ${t}`;
  let resp;
  try {
    resp = await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (e) {
    throw new ApiError(0, "network", `cannot reach the server (${e.message})`);
  }
  const text = await resp.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = null;
    }
  }
  if (!resp.ok) {
    const err = data && data.error;
    const e = new ApiError(
      resp.status,
      err ? err.code : `http_${resp.status}`,
      err ? err.message : `${method} ${path}: HTTP ${resp.status}`,
      err ? err.fields : [],
    );
    if (resp.status === 401) unauthorizedListeners.forEach((f) => f(e));
    throw e;
  }
  return data;
}

export const getJson = (path) => request("GET", path);
export const postJson = (path, body) => request("POST", path, body);

/** The WebSocket URL of a job's live stream (token as `?access_token=` when one is set). */
export function liveUrl(id) {
  const u = new URL(`/api/jobs/${encodeURIComponent(id)}/live`, location.href);
  u.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  const t = currentToken();
  if (t) u.searchParams.set("access_token", t);
  return u.toString();
}
