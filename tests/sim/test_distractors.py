"""Hard negatives: a varied world's cracks, seams, ghost paint and sidewalks change how the road
looks, never where its lanes are or the paint on them."""

from dataclasses import replace

import numpy as np

from sim.distractors import (
    NO_SIDEWALK,
    Distractor,
    Kind,
    Sidewalk,
    shade_distractors,
    shade_sidewalk,
)
from sim.markings import Markings
from sim.mesh import Material
from sim.shading import shade_ground
from sim.world import generate_world


def test_distractors_keep_clear_of_every_stripe_and_plain_worlds_have_none():
    kinds, walks = set(), 0
    for seed in range(300, 316):
        world = generate_world(seed, "urban", varied=True)
        sec = world.section
        stripes = [ln.t + st.offset for ln in sec.lines() for st in ln.stripes]
        for d in world.looks.distractors:
            # The nearest edges of the distractor (wherever it meanders) and of the paint.
            gap = np.min(np.abs(np.array(stripes) - d.t)) - d.wobble - 0.5 * d.width
            assert gap - 0.5 * sec.marking_width >= 0.25
            assert abs(d.t) + 0.5 * d.width <= sec.edge_t
            kinds.add(d.kind)
        walks += world.looks.sidewalk.width > 0
    assert kinds == set(Kind) and 2 < walks < 14
    plain = generate_world(300, "urban").looks
    assert plain.distractors == () and plain.sidewalk == NO_SIDEWALK


def _factor(d, s, t, fp_s=0.01):
    n = np.shape(t)[0]
    return shade_distractors((d,), np.asarray(s, float), np.asarray(t, float),
                             np.full(n, 0.01), np.full(n, fp_s))  # fmt: skip


def test_a_crack_darkens_only_under_it_and_a_seam_is_a_step():
    crack = Distractor(Kind.CRACK, 1.0, 0.05, -0.6, 0.0, 20.0, 0.0, None)
    f = _factor(crack, np.zeros(4), [1.0, 1.02, 1.2, 3.0])
    assert f[0] < 0.5 and f[1] < 0.5 and f[2] == 1.0 and f[3] == 1.0
    seam = Distractor(Kind.SEAM, 1.0, 0.02, 0.2, 0.0, 20.0, 0.0, None)
    f = _factor(seam, np.zeros(4), [-2.0, 0.9, 1.1, 3.0])
    assert np.allclose(f, [1.0, 1.0, 1.2, 1.2])


def test_a_ghost_lines_old_dashes_fade_at_their_ends():
    ghost = Distractor(Kind.GHOST, 1.0, 0.15, 0.3, 0.0, 20.0, 0.0, (3.0, 6.0))
    s = np.array([1.5, 6.0, 0.0, 3.0])  # inside a dash, mid-gap, and both of its ends
    f = _factor(ghost, s, np.full(4, 1.0), fp_s=0.5)
    assert np.isclose(f[0], 1.3) and f[1] == 1.0
    assert np.allclose(f[2:], 1.15)  # half a pixel on the dash: half its contrast
    blurred = _factor(ghost, [6.0], [1.0], fp_s=4.0)  # a long pixel wholly inside the gap
    assert blurred[0] == 1.0


def test_a_sidewalk_shows_its_joints_and_bricks_fade_with_distance():
    slabs = Sidewalk(2.0, False, 1.5, 0.4)
    s, beyond = np.array([0.2, 0.75, 1.5, 0.2]), np.array([0.5, 0.5, 0.5, 2.5])
    fp = np.full(4, 0.005)
    on, grey = shade_sidewalk(slabs, s, beyond, fp, fp)
    assert on.tolist() == [True, True, True, False]
    assert grey[2] < grey[0] and abs(grey[0] - 0.4) < 1e-6  # a joint every 1.5 m
    bricks = Sidewalk(2.0, True, 1.5, 0.4)
    s = np.linspace(0.0, 5.0, 500)
    for fp, lo, hi in ((0.003, 0.02, 1.0), (0.5, 0.0, 1e-6)):
        f = np.full(500, fp)
        _, near = shade_sidewalk(bricks, s, np.full(500, 0.3), f, f)
        assert lo <= near.std() / near.mean() <= hi


def test_shading_paves_the_band_beyond_the_kerb_and_leaves_the_label():
    world = generate_world(5, "urban")
    sec = world.section
    walk = Sidewalk(2.0, False, 1.5, 0.45)
    crack = Distractor(Kind.CRACK, 0.5 * sec.lane_width, 0.08, -0.7, 0.0, 20.0, 0.0, None)
    dirty = replace(world, looks=replace(world.looks, distractors=(crack,), sidewalk=walk))
    markings = Markings(sec, world.seed)
    kerb = sec.verge_t
    t = np.r_[np.linspace(-sec.edge_t + 0.1, sec.edge_t - 0.1, 4000), kerb + 1.0, kerb + 2.5]
    s = np.full(t.shape, 50.3)  # between two of the sidewalk's joints
    material = np.where(np.abs(t) > kerb, Material.VERGE, Material.ASPHALT).astype(np.uint8)
    fp = np.full(t.shape, 0.01, np.float32)
    clean_rgb, clean_label = shade_ground(world, markings, material, s, t, fp, fp, fp)
    rgb, label = shade_ground(dirty, markings, material, s, t, fp, fp, fp)
    assert np.array_equal(label, clean_label)
    road = np.arange(len(t)) < 4000
    under = road & (np.abs(t - crack.t) < 0.03)
    away = road & (np.abs(t - crack.t) > 0.1)
    assert (rgb[under].mean(axis=1) < 0.5 * clean_rgb[under].mean(axis=1)).all()
    assert np.allclose(rgb[away], clean_rgb[away])
    paved, grass = rgb[-2], rgb[-1]
    assert np.array_equal(grass, clean_rgb[-1]) and not np.array_equal(paved, clean_rgb[-2])
    assert abs(paved.std() / paved.mean()) < 0.1 < abs(grass.std() / grass.mean())  # grey, green
