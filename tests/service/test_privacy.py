"""What the published map tells of the people who drove it: counts, lanes cut at the edge of
every privacy zone, and times to the day only."""

from __future__ import annotations

import numpy as np

from mapping_service.core.settings import PrivacyZone
from mapping_service.workers.map_stage import run_fusion
from tests.fusion.world import centre
from tests.service.test_map_fusion import ENU, contributor, fleet, published, put


def test_nothing_inside_a_privacy_zone_is_published(service):
    home = centre(np.arange(0.0, 400.0, 0.5))[0][140]  # 70 m along the street (ENU)
    lat, lon, _ = ENU.geodetic_from_enu(np.array([[*home, 0.0]]))[0]
    service.settings.privacy_zones = [PrivacyZone(lat=lat, lon=lon, radius_m=15.0)]
    me = contributor(service, service.key)
    for t in fleet(4, devices=2):
        assert run_fusion(service.ctx, put(service, t, me)) == "mapped"
    lanes = published(service)
    assert len(lanes) == 14  # the street's 7 lines, each cut in two by the zone
    nearest = []
    for f in lanes:
        c = np.asarray(f["geometry"]["coordinates"])
        enu = ENU.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2])
        nearest.append(np.hypot(*(enu[:, :2] - home).T).min())
    assert min(nearest) >= 15.0 - 0.01
    assert np.median(nearest) < 16.0  # cut at the edge, not further out
    for f in lanes:
        for name in ("first_seen", "last_seen"):
            assert f["properties"][name].endswith("T00:00:00Z")  # the day, not the hour
