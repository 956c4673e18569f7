// The calibration picture of the Depth3DLane paper as SVG: each frame pair's turn r̂_z
// against its focal length f̂ (green: used by the fit, grey: turned too little), the fitted
// focal length and the tolerance band the fit used, and the turn a pair needed to be used.

const NS = "http://www.w3.org/2000/svg";
const W = 640, H = 400, M = { left: 58, right: 14, top: 30, bottom: 42 };

function svg(tag, attrs = {}, text) {
  const node = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}

function percentile(sorted, q) {
  return sorted[Math.min(sorted.length - 1, Math.max(0, Math.round(q * (sorted.length - 1))))];
}

export function drawCalibration(container, pic) {
  const shown = pic.pairs.filter((p) => p.f_hat !== null);
  const fs = shown.map((p) => p.f_hat).sort((a, b) => a - b);
  let lo = fs.length ? percentile(fs, 0.02) : 0.3 * pic.width;
  let hi = fs.length ? percentile(fs, 0.98) : 2 * pic.width;
  if (pic.fx !== null) [lo, hi] = [Math.min(lo, 0.7 * pic.fx), Math.max(hi, 1.3 * pic.fx)];
  for (const p of shown.filter((q) => q.used)) [lo, hi] = [Math.min(lo, p.f_hat), Math.max(hi, p.f_hat)];
  const pad = 0.05 * (hi - lo) + 1;
  [lo, hi] = [lo - pad, hi + pad];
  const span = pic.rz_span;
  const x = (r) => M.left + ((r + span) / (2 * span)) * (W - M.left - M.right);
  const y = (f) => H - M.bottom - ((f - lo) / (hi - lo)) * (H - M.top - M.bottom);
  const clampY = (f) => y(Math.min(hi, Math.max(lo, f)));

  const root = svg("svg", { viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": "calibration plot" });
  root.append(svg("rect", { x: M.left, y: M.top, width: W - M.left - M.right,
    height: H - M.top - M.bottom, fill: "#fff", stroke: "#333" }));
  for (const side of [-1, 1]) {
    const part = pic.band.filter((b) => Math.sign(b.rz) === side);
    if (!part.length) continue;
    const upper = part.map((b) => `${x(b.rz)},${clampY(b.upper)}`);
    const lower = part.slice().reverse().map((b) => `${x(b.rz)},${clampY(b.lower)}`);
    root.append(svg("polygon", { points: [...upper, ...lower].join(" "), class: "band",
      fill: "#1b998b", "fill-opacity": 0.15, stroke: "#1b998b", "stroke-opacity": 0.5 }));
  }
  for (const r of [-pic.r_z_threshold, pic.r_z_threshold]) {
    root.append(svg("line", { x1: x(r), x2: x(r), y1: M.top, y2: H - M.bottom,
      stroke: "#d7263d", "stroke-dasharray": "4 3" }));
  }
  if (pic.fx !== null) {
    root.append(svg("line", { x1: M.left, x2: W - M.right, y1: y(pic.fx), y2: y(pic.fx),
      stroke: "#1b998b", "stroke-width": 2, class: "fit" }));
  }
  let drawn = 0;
  for (const used of [false, true]) {
    for (const p of shown.filter((q) => q.used === used)) {
      if (Math.abs(p.rz) > span || p.f_hat < lo || p.f_hat > hi) continue;
      root.append(svg("circle", { cx: x(p.rz), cy: y(p.f_hat), r: 3, class: used ? "used" : "unused",
        fill: used ? "#1b998b" : "#9aa5b1" }));
      drawn += 1;
    }
  }
  for (let i = 0; i <= 4; i++) {
    const f = lo + (i / 4) * (hi - lo);
    root.append(svg("text", { x: M.left - 6, y: y(f) + 4, "text-anchor": "end", "font-size": 11 }, f.toFixed(0)));
    const r = -span + (i / 4) * 2 * span;
    root.append(svg("text", { x: x(r), y: H - M.bottom + 14, "text-anchor": "middle", "font-size": 11 }, r.toFixed(3)));
  }
  root.append(svg("text", { x: (W + M.left) / 2, y: H - 8, "text-anchor": "middle", "font-size": 12 },
    `r̂_z of each pair (rad); dashed: the turn a pair needs, ±${pic.r_z_threshold}`));
  root.append(svg("text", { x: 14, y: (H - M.bottom + M.top) / 2, "font-size": 12, "text-anchor": "middle",
    transform: `rotate(-90 14 ${(H - M.bottom + M.top) / 2})` }, "f̂ (px)"));
  let title = pic.fx !== null ? `f = ${pic.fx.toFixed(1)} px` : "no focal length";
  if (pic.camera_source === "device") title += " (the device's, from another segment)";
  if (pic.camera_source === "pooled") title += " (this segment's pairs pooled with its device's)";
  root.append(svg("text", { x: M.left, y: 20, "font-size": 13, "font-weight": 600 },
    `${title} · ${pic.verdict} · pairs used ${pic.frames_used} of ${pic.frames_total}`));
  root.dataset.pairsDrawn = String(drawn);
  container.replaceChildren(root);
  return drawn;
}
