// The HTTP side of the public API: the token (kept in localStorage), fetch with Authorization,
// problem+json errors as ApiError, and "this server does not have that yet" detection.

const TOKEN_KEY = 'okrobot.token';

export function getToken() { return localStorage.getItem(TOKEN_KEY) || ''; }
export function setToken(token) {
  if (token) localStorage.setItem(TOKEN_KEY, token); else localStorage.removeItem(TOKEN_KEY);
}

export function authHeaders() {
  const token = getToken();
  return token ? { Authorization: 'Bearer ' + token } : {};
}

/** An answer other than 2xx, with the problem+json fields when the server sent them. */
export class ApiError extends Error {
  constructor(status, problem, path) {
    const detail = problem?.detail || problem?.title || `HTTP ${status}`;
    super(detail);
    this.status = status;
    this.code = problem?.code || '';
    this.field = problem?.field || '';
    this.problem = problem || {};
    this.path = path;
  }
}

/** True when the server lacks the endpoint (no route, method not there yet, or 501). */
export function isUnavailable(err) {
  if (!(err instanceof ApiError)) return false;
  if (err.status === 501 || err.code === 'not_implemented') return true;
  if (err.status === 405) return true;
  return err.status === 404 && err.field === 'path';
}

/** A message a person can act on. */
export function describe(err) {
  if (err instanceof ApiError) {
    if (err.status === 401) {
      return getToken() ? 'The server refused the token: check it on the Connect page.'
                        : 'This server needs a token: enter it on the Connect page.';
    }
    if (isUnavailable(err)) return 'Not available on this server yet: ' + err.message;
    return err.message + (err.status ? ` (HTTP ${err.status}${err.code ? ', ' + err.code : ''})` : '');
  }
  if (err instanceof TypeError) return 'The server is not reachable: ' + err.message;
  return String(err?.message || err);
}

const listeners401 = new Set();
export function on401(fn) { listeners401.add(fn); }

/**
 * Call the API. `body` objects are sent as JSON. Returns parsed JSON, text, a Blob or an
 * ArrayBuffer (`as`), or null for 204. Throws ApiError for non-2xx answers.
 */
export async function api(path, { method = 'GET', body, headers = {}, as = 'json', signal } = {}) {
  const init = { method, headers: { ...authHeaders(), ...headers }, signal };
  if (body !== undefined) {
    init.body = typeof body === 'string' || body instanceof Blob ? body : JSON.stringify(body);
    if (!(body instanceof Blob)) init.headers['Content-Type'] = 'application/json';
  }
  const response = await fetch(path, init);
  if (!response.ok) {
    let problem = null;
    const type = response.headers.get('content-type') || '';
    if (type.includes('json')) { try { problem = await response.json(); } catch { problem = null; } }
    const err = new ApiError(response.status, problem, path);
    if (response.status === 401) listeners401.forEach((fn) => fn(err));
    throw err;
  }
  if (response.status === 204) return null;
  if (as === 'response') return response;
  if (as === 'blob') return response.blob();
  if (as === 'buffer') return response.arrayBuffer();
  if (as === 'text') return response.text();
  return response.json();
}

/** An image URL with auth: fetched as a Blob (img src cannot carry headers). Cached per URL. */
const imageCache = new Map();
export async function imageUrl(path) {
  if (imageCache.has(path)) return imageCache.get(path);
  const promise = api(path, { as: 'blob' }).then((blob) => URL.createObjectURL(blob));
  imageCache.set(path, promise);
  promise.catch(() => imageCache.delete(path));
  return promise;
}
export function forgetImages(prefix) {
  for (const [key, promise] of imageCache) {
    if (key.startsWith(prefix)) { imageCache.delete(key); promise.then((u) => URL.revokeObjectURL(u)).catch(() => {}); }
  }
}

// ---- small formatting helpers shared by the sections
export function fmtBytes(n) {
  if (!Number.isFinite(n)) return '?';
  const units = ['B', 'KB', 'MB', 'GB', 'TB'];
  let i = 0;
  while (n >= 1000 && i < units.length - 1) { n /= 1000; i++; }
  return (i ? n.toFixed(1) : n.toFixed(0)) + ' ' + units[i];
}
export function fmtDuration(s) {
  if (!Number.isFinite(s) || s < 0) return '?';
  if (s < 60) return s.toFixed(s < 10 ? 1 : 0) + ' s';
  const m = Math.floor(s / 60), r = Math.round(s % 60);
  if (m < 60) return `${m} min ${r} s`;
  return `${Math.floor(m / 60)} h ${m % 60} min`;
}
export function fmtTime(epoch_s) {
  if (!epoch_s) return '';
  return new Date(epoch_s * 1000).toLocaleString();
}

/** Build an element: el('p', {class: 'x', text: 'hi'}, child...). */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'text') node.textContent = v;
    else if (k === 'class') node.className = v;
    else if (k.startsWith('on')) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) if (c !== null && c !== undefined) node.append(c);
  return node;
}

export function setResult(node, text, kind = '') {
  node.textContent = text || '';
  node.className = 'result' + (kind ? ' ' + kind : '');
}
