// The segments view, for a key holder: their segments with status and progress, polled while
// shown; one segment's calibration picture, camera, drawn frames and track.
import { ApiError, el, fillList, fixed, getImageUrl, getJson, saveKey, savedKey, when } from "./api.js";
import { drawCalibration } from "./calibration_chart.js";
import { lineColour } from "./lane_style.js";
import { plainStyle } from "./map_view.js";

const POLL_MS = 2000;
const RETRY_MS = 5000; // after an answer that may be temporary (the server away, a 5xx)
const FINAL = new Set(["mapped", "failed", "insufficient_rotation", "deleted"]);
const CALIBRATED = new Set(["calibrated", "detecting", "mapped", "insufficient_rotation"]);

// What the open detail has drawn (read by the browser tests).
export const state = {
  calibrationPairs: null, frames: 0, track: 0, trackDrawn: false, trackLanes: 0,
};

const $ = (id) => document.getElementById(id);
let timer = null;
let shownId = null; // the segment whose detail is open, null for the list
let loaded = {}; // what the open detail has loaded: calibration, frames
let trackMap = null;
let imageUrls = []; // the open detail's frames, in memory until it closes

function progressText(p) {
  return p.total ? `${p.done} / ${p.total} frames` : "";
}

function progressBar(p) {
  const bar = el("progress", null, { max: p.total || 1 });
  bar.value = p.total ? p.done : 0;
  return bar;
}

function showMessage(text) {
  $("segments-status").textContent = text;
}

function schedule(fn, ms = POLL_MS) {
  clearTimeout(timer);
  timer = setTimeout(fn, ms);
}

// A 401, 403 or 404 stays until the user acts; anything else is tried again.
function temporary(err) {
  return !(err instanceof ApiError && [401, 403, 404].includes(err.status));
}

async function pollList() {
  if (shownId !== null) return;
  let body;
  try {
    body = await getJson("/segments?limit=200");
  } catch (err) {
    if (shownId !== null) return;
    failed(err);
    if (temporary(err)) schedule(pollList, RETRY_MS);
    return;
  }
  if (shownId !== null || !savedKey()) return; // another view, or the key forgotten, meanwhile
  const rows = body.segments.map((s) => {
    const tr = el("tr", null, { "data-id": s.id });
    const status = el("span", s.status.replace("_", " "), { class: `badge ${s.status}` });
    const cells = [el("td", s.id.slice(0, 8)), el("td", s.device_id ?? "—"),
      el("td", when(s.recorded_at) ?? "—", { class: "wide" }), el("td"), el("td"),
      el("td", when(s.updated_at), { class: "wide" })];
    cells[3].append(status);
    cells[4].append(progressBar(s.progress), el("span", ` ${progressText(s.progress)}`, { class: "muted wide" }));
    tr.append(...cells);
    tr.addEventListener("click", () => { location.hash = `#/segments/${s.id}`; });
    return tr;
  });
  $("segment-rows").replaceChildren(...rows);
  $("segment-list").hidden = false;
  showMessage(`${body.total} segment${body.total === 1 ? "" : "s"}` + (body.total > body.segments.length ? `, the newest ${body.segments.length} shown` : ""));
  schedule(pollList);
}

function failed(err) {
  if (err instanceof ApiError && err.status === 401) $("key-form").classList.remove("signed-in");
  $("segment-list").hidden = true;
  $("segment-detail").hidden = true;
  showMessage(err instanceof ApiError && err.status === 401 ? `${err.message}. Enter your key above.` : err.message);
}

async function pollDetail(id) {
  if (shownId !== id) return;
  let seg;
  try {
    seg = await getJson(`/segments/${id}`);
  } catch (err) {
    if (shownId !== id) return;
    if (temporary(err)) {
      showMessage(`${err.message}; trying again`);
      schedule(() => pollDetail(id), RETRY_MS);
    } else {
      failed(err);
    }
    return;
  }
  if (shownId !== id) return; // another view opened meanwhile
  showMessage("");
  $("detail-title").textContent = `Segment ${seg.id.slice(0, 8)}` + (seg.device_id ? ` · ${seg.device_id}` : "");
  const badge = $("detail-status");
  badge.textContent = seg.status.replace("_", " ");
  badge.className = `badge ${seg.status}`;
  $("detail-progress").max = seg.progress.total || 1;
  $("detail-progress").value = seg.progress.total ? seg.progress.done : 0;
  $("detail-progress-text").textContent = progressText(seg.progress);
  $("detail-error").hidden = !seg.error;
  $("detail-error").textContent = seg.error ?? "";
  if (CALIBRATED.has(seg.status) && !loaded.calibration) loaded.calibration = loadCalibration(id);
  if (FINAL.has(seg.status) && !loaded.frames) loaded.frames = loadFrames(id);
  if (!FINAL.has(seg.status)) schedule(() => pollDetail(id));
}

async function loadCalibration(id) {
  try {
    const pic = await getJson(`/segments/${id}/calibration`);
    if (shownId !== id) return; // another view opened meanwhile
    state.calibrationPairs = drawCalibration($("calibration-chart"), pic);
    fillList($("camera-props"), [
      ["focal length", fixed(pic.fx, 1, " px")],
      ["verdict", pic.verdict + ({ device: " (the device's camera)",
        pooled: " (pooled with the device's earlier segments)" }[pic.camera_source] || "")],
      ["pairs used", `${pic.frames_used} of ${pic.frames_total}`],
      ["camera height", fixed(pic.camera_height_m, 2, " m")],
      ["pitch", fixed(pic.pitch_deg, 2, "°")],
    ]);
  } catch (err) {
    $("calibration-chart").textContent = err.message;
  }
}

async function loadFrames(id) {
  const list = await getJson(`/segments/${id}/frames`).catch((err) => err);
  if (list instanceof Error) {
    $("frames").textContent = list.message;
  } else {
    const figures = await Promise.all(list.map(async (f) => {
      const img = el("img", null, { alt: `frame ${f.frame_index} with ${f.lanes} lanes` });
      try {
        img.src = await getImageUrl(f.url);
      } catch (err) {
        return el("p", `frame ${f.frame_index}: ${err.message}`, { class: "error" });
      }
      imageUrls.push(img.src);
      const fig = el("figure");
      fig.append(img, el("figcaption", `frame ${f.frame_index} · ${f.t_s.toFixed(1)} s · ${f.lanes} lanes`));
      return fig;
    }));
    if (shownId !== id) return;
    $("frames").replaceChildren(...figures);
    if (!figures.length) $("frames").textContent = "No frames were drawn for this segment.";
    state.frames = figures.length;
  }
  const track = await getJson(`/segments/${id}/track`).catch(() => null);
  const line = track?.features[0]?.geometry.coordinates ?? [];
  if (shownId === id && line.length >= 2) showTrack(track);
  else if (shownId === id) $("track-map").textContent = "No track yet.";
}

function showTrack(track) {
  const coords = track.features[0].geometry.coordinates;
  const bounds = coords.reduce((b, c) => b.extend([c[0], c[1]]), new maplibregl.LngLatBounds(coords[0], coords[0]));
  trackMap?.remove();
  trackMap = new maplibregl.Map({
    container: "track-map", attributionControl: false,
    style: plainStyle({ track: { type: "geojson", data: track } }, [{
      id: "track", type: "line", source: "track",
      paint: { "line-color": "#e63946", "line-width": 3 },
    }]),
    bounds, fitBoundsOptions: { padding: 30, maxZoom: 19 },
  });
  trackMap.addControl(new maplibregl.ScaleControl({ unit: "metric" }), "bottom-left");
  trackMap.on("idle", () => { state.trackDrawn = true; });
  state.track = coords.length;
  // The lane map round the track, under it (once the map's style is in: its "load" event).
  const shown = trackMap;
  const styled = new Promise((resolve) => shown.once("load", resolve));
  const box = [bounds.getWest(), bounds.getSouth(), bounds.getEast(), bounds.getNorth()];
  const lanes = getJson(`/map/lanes?bbox=${box.map((x) => x.toFixed(6)).join(",")}&limit=1000`);
  Promise.all([lanes, styled])
    .then(([found]) => {
      if (shown !== trackMap) return;
      shown.addSource("lanes", { type: "geojson", data: found });
      shown.addLayer({ id: "lanes", type: "line", source: "lanes",
        paint: { "line-color": lineColour("category"), "line-width": 1.5 } }, "track");
      state.trackLanes = found.features.length;
    })
    .catch(() => {}); // the track alone is still worth showing
}

export function showSegments(id) {
  clearTimeout(timer);
  shownId = id;
  loaded = {};
  imageUrls.forEach((u) => URL.revokeObjectURL(u));
  imageUrls = [];
  state.calibrationPairs = null;
  state.frames = 0;
  state.track = 0;
  state.trackDrawn = false;
  state.trackLanes = 0;
  $("key").value = savedKey();
  $("key-form").classList.toggle("signed-in", Boolean(savedKey()));
  $("key-shown").textContent = savedKey() ? `${savedKey().slice(0, 15)}…` : "";
  if (!savedKey()) {
    $("segment-list").hidden = true;
    $("segment-detail").hidden = true;
    showMessage("Enter your API key to see your segments.");
    return;
  }
  showMessage("");
  $("segment-list").hidden = id !== null;
  $("segment-detail").hidden = id === null;
  if (id === null) {
    pollList();
  } else {
    trackMap?.remove();
    trackMap = null;
    for (const node of ["calibration-chart", "camera-props", "frames", "track-map"]) $(node).replaceChildren();
    pollDetail(id);
  }
}

export function stopSegments() {
  clearTimeout(timer);
  shownId = undefined;
}

export function setupKeyForm(onChange) {
  $("key-form").addEventListener("submit", (e) => {
    e.preventDefault();
    saveKey($("key").value.trim());
    onChange();
  });
  $("key-forget").addEventListener("click", () => {
    saveKey("");
    $("key").value = "";
    onChange();
  });
}
