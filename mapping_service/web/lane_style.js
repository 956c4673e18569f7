// How lanes are coloured: by OpenLane category, or by the map's confidence in them.
import { el } from "./api.js";

// OpenLane's lane categories (the ones the service writes).
export const CATEGORIES = {
  0: "unknown", 1: "white dashed", 2: "white solid", 3: "double white dashed",
  4: "double white solid", 5: "white left dashed, right solid",
  6: "white left solid, right dashed", 7: "yellow dashed", 8: "yellow solid",
  9: "double yellow dashed", 10: "double yellow solid", 11: "yellow left dashed, right solid",
  12: "yellow left solid, right dashed", 13: "fishbone", 14: "other", 20: "left kerb",
  21: "right kerb",
};

// Lines drawn white or yellow on the road are drawn grey-blue or amber on the pale map.
const CATEGORY_COLOURS = [
  [[1, 3], "#5b8fc7", "white dashed"],
  [[2, 4, 5, 6], "#1d3557", "white solid"],
  [[7, 9, 11, 12], "#f0a202", "yellow dashed"],
  [[8, 10], "#c2410c", "yellow solid"],
  [[20, 21], "#8d6e63", "kerb"],
];
const OTHER_COLOUR = "#9b5de5";

const CONFIDENCE_STOPS = [[0, "#d7263d"], [0.5, "#e9c46a"], [1, "#1b998b"]];

export function categoryName(c) {
  return CATEGORIES[c] ?? `category ${c}`;
}

export function lineColour(mode) {
  if (mode === "confidence") {
    return ["interpolate", ["linear"], ["get", "confidence"], ...CONFIDENCE_STOPS.flat()];
  }
  const match = ["match", ["get", "category"]];
  for (const [cats, colour] of CATEGORY_COLOURS) match.push(cats, colour);
  match.push(OTHER_COLOUR);
  return match;
}

export function fillLegend(node, mode) {
  node.replaceChildren();
  const rows =
    mode === "confidence"
      ? CONFIDENCE_STOPS.map(([v, colour]) => [colour, `confidence ${v}`])
      : [...CATEGORY_COLOURS.map(([, colour, name]) => [colour, name]), [OTHER_COLOUR, "other"]];
  for (const [colour, name] of rows) {
    const swatch = el("i");
    swatch.style.background = colour;
    const row = el("div");
    row.append(swatch, el("span", name));
    node.append(row);
  }
}
