"""``lanemap export``: the published map in a box as GeoJSON, and as a Lanelet2 map whose
lanelets pair neighbouring lines a lane apart and which the ``lanelet2`` package loads."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geometry.geodesy import LocalENU
from geometry.polyline import point_to_polyline_distance
from mapping_service.cli.export import export_text
from mapping_service.cli.main import main
from mapping_service.core.tables import MapLane
from mapping_service.map.repository import BBox
from tests.backends import missing
from tests.fusion.world import LINES, true_line

ENU = LocalENU(52.0, 5.0, 40.0)
BOX = BBox(4.99, 51.99, 5.02, 52.01)


@pytest.fixture
def street(service):
    """The synthetic street's seven lines as published map lanes, and one candidate."""
    with service.sessions() as s:
        for k, (t, cat) in enumerate(LINES + ((12.0, 1),)):
            pts = true_line(t)[::4]
            geo = ENU.geodetic_from_enu(np.column_stack([pts, np.full(len(pts), 1.0)]))
            coords = np.round(geo[:, [1, 0, 2]], 8)
            s.add(MapLane(
                category=cat, n_observations=5, n_contributors=2, n_devices=3, confidence=0.7,
                published=k < len(LINES), coordinates=json.dumps(coords.tolist()),
                min_lon=coords[:, 0].min(), min_lat=coords[:, 1].min(),
                max_lon=coords[:, 0].max(), max_lat=coords[:, 1].max(),
            ))  # fmt: skip
        s.commit()
    return service


def test_geojson_export_holds_the_published_lanes(street):
    with street.sessions() as s:
        text, summary = export_text(s, BOX, "geojson")
        with_candidates, _ = export_text(s, BOX, "geojson", candidates=True)
    fc = json.loads(text)
    assert fc["type"] == "FeatureCollection" and len(fc["features"]) == len(LINES)
    assert summary == f"{len(LINES)} lanes"
    assert len(json.loads(with_candidates)["features"]) == len(LINES) + 1


def test_the_lanelet2_export_loads_with_lanelet2(street, tmp_path):
    try:
        import lanelet2
    except ImportError:
        missing("lanelet2 is not installed")
    with street.sessions() as s:
        text, summary = export_text(s, BOX, "lanelet2")
    # Lines 2.1 m apart (a road edge and its edge line) are no lane; the four lanes are.
    assert summary == f"{len(LINES)} lane lines, 4 lanelets"
    path = tmp_path / "map.osm"
    path.write_text(text)
    origin = lanelet2.io.Origin(52.0, 5.0)
    lmap = lanelet2.io.load(str(path), lanelet2.projection.UtmProjector(origin))
    lanelets = list(lmap.laneletLayer)
    assert len(lanelets) == 4
    for ll in lanelets:
        centre = [(p.x, p.y) for p in ll.centerline]
        length = float(np.linalg.norm(np.diff(np.array(centre), axis=0), axis=1).sum())
        assert 300.0 < length < 420.0
        left = np.array([(p.x, p.y) for p in ll.leftBound])
        right = np.array([(p.x, p.y) for p in ll.rightBound])
        assert 2.9 < np.median(point_to_polyline_distance(left, right)) < 3.4
        assert ll.attributes["subtype"] == "road"
        assert {ll.leftBound.attributes["type"], ll.rightBound.attributes["type"]} == {"line_thin"}


def test_a_bad_box_is_a_clear_error(tmp_path, capsys):
    code = main(["export", "--bbox", "5,52,4", "--data-dir", str(tmp_path)])
    assert code == 2 and "--bbox" in capsys.readouterr().err
