// The map view: published lanes over a plain background, fetched for the box in view as it
// moves (GET /map/lanes, every page), coloured by category or confidence; a click shows a
// lane's properties.
import { day, fillList, fixed, getJson } from "./api.js";
import { categoryName, fillLegend, lineColour } from "./lane_style.js";

const MAX_PAGES = 10; // 10 000 lanes at most in view
const PAGE = 1000;
const CLICK_SLOP_PX = 6;

// What the view shows (read by the browser tests): lanes fetched for ``bbox`` (``loads``
// counts the fetches), and ``idle`` once MapLibre has drawn everything it was given.
export const state = {
  lanes: 0, bbox: null, loads: 0, error: null, selected: null, idle: false,
};

export function plainStyle(sources = {}, layers = []) {
  return {
    version: 8,
    sources,
    layers: [{ id: "background", type: "background", paint: { "background-color": "#f4f3ef" } }, ...layers],
  };
}

function boxOf(map) {
  const b = map.getBounds();
  const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));
  return [clamp(b.getWest(), -180, 180), clamp(b.getSouth(), -90, 90),
          clamp(b.getEast(), -180, 180), clamp(b.getNorth(), -90, 90)];
}

export function createMapView() {
  const status = document.getElementById("map-status");
  let waiting = ""; // what /map/extent says of the candidates, kept beside every count
  const map = new maplibregl.Map({
    container: "map",
    style: plainStyle(
      { lanes: { type: "geojson", data: { type: "FeatureCollection", features: [] } } },
      [{
        id: "lanes", type: "line", source: "lanes",
        layout: { "line-cap": "round", "line-join": "round" },
        paint: {
          "line-color": lineColour("category"),
          "line-width": ["interpolate", ["linear"], ["zoom"], 14, 1.5, 18, 4, 22, 10],
        },
      }, {
        id: "lane-selected", type: "line", source: "lanes", filter: ["==", ["id"], -1],
        paint: { "line-color": "#e63946", "line-width": 3, "line-gap-width": 2 },
      }],
    ),
    center: [0, 0], zoom: 1, attributionControl: false,
  });
  map.addControl(new maplibregl.NavigationControl({ showCompass: false }), "top-right");
  map.addControl(new maplibregl.ScaleControl({ unit: "metric", maxWidth: 120 }), "bottom-left");

  let controller = null;
  let asked = null; // the box last fetched (or being fetched)
  let ready = false; // the style and its lanes source exist (isStyleLoaded() is also false
  // while a source is re-tiled after a move, so it cannot tell)
  map.once("load", () => {
    ready = true;
    load();
  });
  async function load() {
    if (!ready) return; // the "load" event will
    const bbox = boxOf(map);
    if (asked === bbox.join(",")) return; // the same view again
    asked = bbox.join(",");
    controller?.abort();
    controller = new AbortController();
    const signal = controller.signal;
    const features = [];
    let url = `/map/lanes?bbox=${bbox.map((x) => x.toFixed(6)).join(",")}&limit=${PAGE}`;
    try {
      for (let page = 0; url && page < MAX_PAGES; page++) {
        const body = await getJson(url, { signal });
        features.push(...body.features);
        url = (body.links || []).find((l) => l.rel === "next")?.href;
      }
    } catch (err) {
      if (err.name === "AbortError") return;
      asked = null; // tried again on the next move
      state.error = err.message;
      status.textContent = err.status === 400 ? `Zoom in to see lanes (${err.message}).` : err.message;
      return;
    }
    state.idle = false;
    map.getSource("lanes").setData({ type: "FeatureCollection", features });
    Object.assign(state, { lanes: features.length, bbox, error: null });
    state.loads += 1;
    status.textContent =
      `${features.length} lanes in view` + (url ? " (more: zoom in)" : "") + waiting;
  }

  let timer = null;
  map.on("moveend", () => {
    clearTimeout(timer);
    timer = setTimeout(load, 150);
  });

  const colourBy = document.getElementById("colour-by");
  const legend = document.getElementById("legend");
  map.on("idle", () => { state.idle = true; });
  colourBy.addEventListener("change", () => {
    state.idle = false;
    map.setPaintProperty("lanes", "line-color", lineColour(colourBy.value));
    fillLegend(legend, colourBy.value);
  });
  fillLegend(legend, colourBy.value);

  const info = document.getElementById("lane-info");
  map.on("click", (e) => {
    const { x, y } = e.point;
    const hits = map.queryRenderedFeatures(
      [[x - CLICK_SLOP_PX, y - CLICK_SLOP_PX], [x + CLICK_SLOP_PX, y + CLICK_SLOP_PX]],
      { layers: ["lanes"] },
    );
    if (!hits.length) return;
    showLane(hits[0]);
  });
  map.on("mousemove", (e) => {
    const hits = map.queryRenderedFeatures(e.point, { layers: ["lanes"] });
    map.getCanvas().style.cursor = hits.length ? "pointer" : "";
  });
  document.getElementById("lane-close").addEventListener("click", () => {
    info.hidden = true;
    state.selected = null;
    map.setFilter("lane-selected", ["==", ["id"], -1]);
  });

  function showLane(feature) {
    const p = feature.properties;
    state.selected = p.id;
    map.setFilter("lane-selected", ["==", ["id"], feature.id]);
    document.getElementById("lane-title").textContent = `Lane ${p.id}`;
    fillList(document.getElementById("lane-props"), [
      ["category", categoryName(p.category)],
      ["observations", `${p.n_observations} traversals, ${p.n_detections} frames`],
      ["contributors", p.n_contributors],
      ["devices", p.n_devices],
      ["spread", fixed(p.sigma_m, 2, " m")],
      ["confidence", fixed(p.confidence, 2)],
      ["first seen", day(p.first_seen)],
      ["last seen", day(p.last_seen)],
    ]);
    info.hidden = false;
  }

  async function start() {
    try {
      const extent = await getJson("/map/extent");
      if (extent.bbox) {
        map.fitBounds([[extent.bbox[0], extent.bbox[1]], [extent.bbox[2], extent.bbox[3]]],
                      { padding: 40, animate: false, maxZoom: 19 });
      } else {
        status.textContent = "No published lanes yet.";
      }
      if (extent.candidates > 0) {
        // Why the map may look empty: lanes wait until enough drives agree on them.
        waiting = ` ${extent.candidates} candidate lane(s) wait for publication (a lane is ` +
          `published once ${extent.publish_min_traversals} traversals from ` +
          `${extent.publish_min_devices} devices have seen it).`;
        status.textContent += waiting;
      }
    } catch (err) {
      status.textContent = err.message;
    }
    load(); // (once ready; the fitted view's moveend asks for the same box, fetched once)
  }
  start();
  return map;
}
