// Talking to the LaneMap API of the server that served this page: the key (kept in this
// browser's localStorage), JSON and image requests, and errors as readable messages.

const KEY_ITEM = "lanemap.key";

export function savedKey() {
  return localStorage.getItem(KEY_ITEM) || "";
}

export function saveKey(key) {
  if (key) localStorage.setItem(KEY_ITEM, key);
  else localStorage.removeItem(KEY_ITEM);
}

export class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

async function request(path, { key = savedKey(), signal } = {}) {
  const headers = key ? { Authorization: `Bearer ${key}` } : {};
  let response;
  try {
    response = await fetch(path, { headers, signal });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, "the server cannot be reached");
  }
  if (!response.ok) {
    let message = `${response.status} ${response.statusText}`;
    try {
      const body = await response.json();
      if (body.message) message = body.message;
    } catch (_) {
      // not JSON: the status line says it
    }
    throw new ApiError(response.status, message);
  }
  return response;
}

export async function getJson(path, options) {
  return (await request(path, options)).json();
}

// An image the API serves to key holders only: fetched with the key, shown from memory.
export async function getImageUrl(path, options) {
  const blob = await (await request(path, options)).blob();
  return URL.createObjectURL(blob);
}

// Builds an element with text content (never HTML, so nothing from the server is markup).
export function el(tag, text, attrs = {}) {
  const node = document.createElement(tag);
  if (text !== undefined && text !== null) node.textContent = String(text);
  for (const [name, value] of Object.entries(attrs)) node.setAttribute(name, value);
  return node;
}

// A definition list's entries, [label, value] pairs; values null or undefined are "—".
export function fillList(dl, entries) {
  dl.replaceChildren();
  for (const [label, value] of entries) {
    dl.append(el("dt", label), el("dd", value ?? "—"));
  }
}

export function fixed(x, digits, unit = "") {
  return x === null || x === undefined ? null : `${Number(x).toFixed(digits)}${unit}`;
}

export function day(iso) {
  return iso ? iso.slice(0, 10) : null;
}

export function when(iso) {
  return iso ? new Date(iso).toLocaleString() : null;
}
