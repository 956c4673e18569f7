"""The map as a Lanelet2 OSM file: lane lines become line strings tagged by their marking
(Lanelet2's ``line_thin`` dashed/solid, ``curbstone`` for road edges), and every two lines that
run side by side a lane's width apart become the left and right bounds of a lanelet, over the
stretch they share. Nodes carry ``ele`` (ellipsoidal height), as Autoware's flavour asks.

The fused lines say nothing of the direction lanes are driven in, so lanelets are written
``one_way=no``; each lanelet has bound copies of its own (neighbouring lanelets do not share
line strings), which Lanelet2 loads and routes over, but an editor will show them twice."""

from __future__ import annotations

import json
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from geometry.geodesy import LocalENU
from geometry.polyline import bounding_box, boxes_near
from geometry.station_frame import StationFrame

#: Two lines are the bounds of one lane when this far apart (m) over at least ``MIN_SHARED_M``.
LANE_WIDTH_M = (2.3, 4.8)
MIN_SHARED_M = 10.0
#: OpenLane category -> Lanelet2 (type, subtype, colour).
MARKINGS = {
    1: ("line_thin", "dashed", "white"), 2: ("line_thin", "solid", "white"),
    3: ("line_thin", "dashed_dashed", "white"), 4: ("line_thin", "solid_solid", "white"),
    5: ("line_thin", "dashed_solid", "white"), 6: ("line_thin", "solid_dashed", "white"),
    7: ("line_thin", "dashed", "yellow"), 8: ("line_thin", "solid", "yellow"),
    9: ("line_thin", "dashed_dashed", "yellow"), 10: ("line_thin", "solid_solid", "yellow"),
    11: ("line_thin", "dashed_solid", "yellow"), 12: ("line_thin", "solid_dashed", "yellow"),
    20: ("curbstone", "high", None), 21: ("curbstone", "high", None),
}  # fmt: skip


@dataclass(frozen=True)
class Lanelet:
    left: np.ndarray  # (n, 3) ENU, in the lanelet's direction
    right: np.ndarray
    left_category: int
    right_category: int


def pair_lanelets(lines: list[np.ndarray], categories: list[int]) -> list[Lanelet]:
    """A lanelet for each line and its nearest neighbour on the left a lane's width away."""
    out, paired = [], set()
    boxes = np.array([bounding_box(ln) for ln in lines])
    for i, line in enumerate(lines):
        frame = StationFrame(line)
        best = None
        for j in boxes_near(boxes[i], boxes, LANE_WIDTH_M[1]):
            other = lines[j]
            if j == i:
                continue
            s, d = frame.project(other)
            inside = (s >= 0) & (s <= frame.length)
            if inside.sum() < 2:
                continue
            lo, hi = float(s[inside].min()), float(s[inside].max())
            width = float(np.median(d[inside]))
            fits = hi - lo >= MIN_SHARED_M and LANE_WIDTH_M[0] <= width <= LANE_WIDTH_M[1]
            if fits and (best is None or width < best[0]):
                best = (width, j, lo, hi, s)
        if best is None:
            continue
        _, j, lo, hi, s = best
        if frozenset((i, j)) in paired:  # the same lane, found from its other side
            continue
        paired.add(frozenset((i, j)))
        own_s = frame.project(line)[0]
        keep_r = (own_s >= lo) & (own_s <= hi)
        keep_l = (s >= lo) & (s <= hi)
        right, left = line[keep_r], lines[j][keep_l]
        left = left[np.argsort(s[keep_l])]
        if len(right) >= 2 and len(left) >= 2:
            out.append(Lanelet(left, right, categories[j], categories[i]))
    return out


class _Osm:
    def __init__(self, enu: LocalENU):
        self.enu, self.parts, self.next_id = enu, [], -1

    def _id(self) -> int:
        self.next_id -= 1
        return self.next_id + 1

    def way(self, points: np.ndarray, category: int) -> int:
        geo = self.enu.geodetic_from_enu(points)
        refs = []
        for lat, lon, h in geo.tolist():
            nid = self._id()
            refs.append(nid)
            self.parts.append(
                f'  <node id="{nid}" visible="true" version="1" lat="{lat:.9f}" lon="{lon:.9f}">'
                f'<tag k="ele" v="{h:.3f}"/></node>'
            )
        kind, subtype, colour = MARKINGS.get(category, ("line_thin", "solid", "white"))
        tags = {"type": kind, "subtype": subtype, "lanemap:category": str(category)}
        if colour:
            tags["color"] = colour
        wid = self._id()
        body = "".join(f'<nd ref="{r}"/>' for r in refs) + _tags(tags)
        self.parts.append(f'  <way id="{wid}" visible="true" version="1">{body}</way>')
        return wid

    def lanelet(self, left: int, right: int) -> None:
        tags = {"type": "lanelet", "subtype": "road", "location": "urban", "one_way": "no"}
        members = (
            f'<member type="way" ref="{left}" role="left"/>'
            f'<member type="way" ref="{right}" role="right"/>'
        )
        rid = self._id()
        self.parts.append(
            f'  <relation id="{rid}" visible="true" version="1">{members}{_tags(tags)}</relation>'
        )


def _tags(tags: dict[str, str]) -> str:
    return "".join(f"<tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items())


def lanelet2_osm(features: list[dict]) -> tuple[str, int]:
    """The OSM XML of the map lanes ``features`` (GeoJSON Features) and how many lanelets it
    holds. Every lane line is written; the lanelets between them follow."""
    if not features:
        return "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\"/>\n", 0
    coords = [np.asarray(f["geometry"]["coordinates"], dtype=float) for f in features]
    allc = np.concatenate(coords)
    enu = LocalENU(float(allc[:, 1].mean()), float(allc[:, 0].mean()), 0.0)
    lines = [enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2]) for c in coords]
    cats = [int(f["properties"]["category"]) for f in features]
    osm = _Osm(enu)
    for line, cat in zip(lines, cats):
        osm.way(line, cat)
    lanelets = pair_lanelets(lines, cats)
    for ll in lanelets:
        osm.lanelet(osm.way(ll.left, ll.left_category), osm.way(ll.right, ll.right_category))
    head = "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\" generator=\"lanemap\">"
    return "\n".join([head, *osm.parts, "</osm>", ""]), len(lanelets)


def geojson_collection(features: list[dict]) -> str:
    return json.dumps({"type": "FeatureCollection", "features": features}, separators=(",", ":"))
