"""Every centre-line style paints its stripes where its category says, dashes and all."""

import dataclasses

import numpy as np
import pytest

from geometry.transforms import se3_inverse, transform_points
from sim.cross_section import CENTRE_STYLES, YELLOW_LDASH_RSOLID, category_seen_from
from sim.markings import Markings
from sim.mesh import Material
from sim.renderer import Renderer


@pytest.mark.parametrize("style", sorted(CENTRE_STYLES))
def test_centre_line_stripes_are_painted_as_their_category_says(simulated, style):
    section = dataclasses.replace(simulated.world.section, centre_style=style)
    world = dataclasses.replace(simulated.world, section=section)
    line = next(ln for ln in section.lines() if ln.t == 0.0)
    assert line.category == style and len(line.stripes) == len(CENTRE_STYLES[style])
    plan = simulated.plans[0]
    markings = Markings(section, world.seed)
    painted_hits, gap_hits = [], []
    for k in (0, 8, 16):
        t = float(plan.times[k])
        T = plan.trajectory.T_enu_from_ego(t) @ plan.vehicle.T_ego_from_cam
        s_cam, d = plan.trajectory.station_at(t), plan.trajectory.direction
        frame = Renderer(world).render(plan.vehicle.camera, T, t, s_cam, d, plan.lighting, 0)
        s = s_cam + d * np.arange(4.0, 30.0, 0.25)
        for i, stripe in enumerate(line.stripes):
            tt = np.full(s.shape, line.t + stripe.offset)
            pts = world.centreline.point(s, tt, section.surface_height(tt))
            uv, z = plan.vehicle.camera.project(transform_points(se3_inverse(T), pts))
            ok = plan.vehicle.camera.in_image(uv) & (z > 0)
            label = np.full(len(s), -1)
            label[ok] = frame.label[uv[ok, 1].astype(int), uv[ok, 0].astype(int)]
            u = np.mod(s - markings.phase[line.line_id], markings.period)
            clear = (
                np.minimum(np.abs(u - section.dash_length), np.minimum(u, markings.period - u))
                > 0.5
            ) | (not stripe.dashed)
            paint = markings.painted(line, s, i)
            painted_hits += list(label[ok & clear & paint] == Material.MARKING)
            if stripe.dashed:
                gap_hits += list(label[ok & clear & ~paint] != Material.MARKING)
            else:
                assert paint.all()
    assert len(painted_hits) > 50 and np.mean(painted_hits) > 0.9
    if any(stripe.dashed for stripe in line.stripes):
        assert len(gap_hits) > 20 and np.mean(gap_hits) > 0.9


def test_one_sided_lines_mirror_when_driven_the_other_way():
    assert category_seen_from(YELLOW_LDASH_RSOLID, -1) == YELLOW_LDASH_RSOLID + 1
    assert category_seen_from(YELLOW_LDASH_RSOLID, 1) == YELLOW_LDASH_RSOLID
