// The page's views, chosen by the address's fragment: #/map, #/segments, #/segments/<id>.
// What each view has drawn is kept in window.lanemap (read by the browser tests).
import { createMapView, state as mapState } from "./map_view.js";
import { setupKeyForm, showSegments, state as segmentsState, stopSegments } from "./segments_view.js";

maplibregl.setWorkerUrl(new URL("vendor/maplibre-gl-csp-worker.js", document.baseURI).href);

let map = null;

function route() {
  const parts = (location.hash || "#/map").slice(2).split("/");
  const view = parts[0] === "segments" ? "segments" : "map";
  document.getElementById("view-map").hidden = view !== "map";
  document.getElementById("view-segments").hidden = view !== "segments";
  document.getElementById("nav-map").classList.toggle("active", view === "map");
  document.getElementById("nav-segments").classList.toggle("active", view === "segments");
  if (view === "map") {
    stopSegments();
    if (map === null) {
      map = createMapView();
      window.lanemap.map = map;
    } else {
      map.resize();
    }
  } else {
    showSegments(parts[1] || null);
  }
  window.lanemap.view = view;
}

window.lanemap = { map: null, view: null, mapState, segmentsState };
setupKeyForm(route);
window.addEventListener("hashchange", route);
route();
