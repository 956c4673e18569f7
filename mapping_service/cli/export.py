"""``lanemap export``: the map inside a box written to a file, as GeoJSON (what
``GET /map/lanes`` serves) or as a Lanelet2 OSM map (``lanelet2_export``), read straight from
the service's database."""

from __future__ import annotations

import argparse
import sys

from mapping_service.core.errors import ApiError
from mapping_service.map.lanelet2 import geojson_collection, lanelet2_osm
from mapping_service.map.repository import all_lanes_in_bbox
from mapping_service.map.service import parse_bbox


def export_text(session, box, fmt: str, candidates: bool = False) -> tuple[str, str]:
    """The file's text and a line saying what it holds."""
    features = all_lanes_in_bbox(session, box, candidates)
    if fmt == "lanelet2":
        text, n_lanelets = lanelet2_osm(features)
        return text, f"{len(features)} lane lines, {n_lanelets} lanelets"
    return geojson_collection(features), f"{len(features)} lanes"


def run_export(args: argparse.Namespace, settings) -> int:
    from mapping_service.core.database import engine_for, session_factory

    try:
        box = parse_bbox(args.bbox, settings.max_bbox_area_deg2)
    except ApiError as err:
        print(f"lanemap export: --bbox: {err.message}", file=sys.stderr)
        return 2
    with session_factory(engine_for(settings.resolved_database_url))() as session:
        text, summary = export_text(session, box, args.format, args.candidates)
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text)
        print(f"wrote {args.out}: {summary}", file=sys.stderr)
    return 0
