"""Hard negatives: a varied world's cracks, seams, ghost paint and sidewalks change how the road
looks, never where its lanes are."""

from dataclasses import replace

import numpy as np

from sim.distractors import CRACK, Distractor, Sidewalk, shade_distractors, shade_sidewalk
from sim.markings import Markings
from sim.mesh import Material
from sim.shading import shade_ground
from sim.world import generate_world


def test_distractors_keep_off_the_true_lines_and_plain_worlds_have_none():
    kinds, walks = set(), 0
    for seed in range(300, 316):
        world = generate_world(seed, "urban", varied=True)
        lines = np.array([ln.t for ln in world.section.lines()])
        for d in world.looks.distractors:
            assert np.min(np.abs(lines - d.t)) >= 0.25 + d.wobble
            assert abs(d.t) < world.section.edge_t
            kinds.add(d.kind)
        walks += world.looks.sidewalk.width > 0
    assert kinds == {0, 1, 2, 3} and 2 < walks < 14
    assert generate_world(300, "urban").looks.distractors == ()


def test_a_crack_darkens_only_the_road_under_it():
    crack = Distractor(CRACK, 1.0, 0.05, -0.6, 0.0, 20.0, 0.0, None)
    t = np.array([1.0, 1.02, 1.2, 3.0])
    f = shade_distractors((crack,), np.zeros(4), t, np.full(4, 0.01), np.full(4, 0.01))
    assert f[0] < 0.5 and f[1] < 0.5 and f[2] == 1.0 and f[3] == 1.0


def test_a_sidewalk_covers_its_width_and_shows_its_joints():
    walk = Sidewalk(2.0, False, 1.5, 0.4)
    s = np.array([0.2, 0.75, 1.5, 0.2])
    beyond = np.array([0.5, 0.5, 0.5, 2.5])
    on, grey = shade_sidewalk(walk, s, beyond, np.full(4, 0.005))
    assert on.tolist() == [True, True, True, False]
    assert grey[2] < grey[0] and abs(grey[0] - 0.4) < 1e-6  # a joint every 1.5 m


def test_the_label_does_not_see_the_distractors():
    world = generate_world(5, "urban")
    sec = world.section
    crack = Distractor(CRACK, 0.5 * sec.lane_width, 0.08, -0.7, 0.0, 20.0, 0.0, None)
    dirty = replace(world, looks=replace(world.looks, distractors=(crack,)))
    t = np.linspace(-sec.edge_t + 0.1, sec.edge_t - 0.1, 4000)
    s = np.full(t.shape, 50.0)
    material = np.full(t.shape, Material.ASPHALT, np.uint8)
    fp = np.full(t.shape, 0.01, np.float32)
    markings = Markings(sec, world.seed)
    clean_rgb, clean_label = shade_ground(world, markings, material, s, t, fp, fp, fp)
    rgb, label = shade_ground(dirty, markings, material, s, t, fp, fp, fp)
    assert np.array_equal(label, clean_label)
    under = np.abs(t - crack.t) < 0.03
    assert (rgb[under].mean(axis=1) < 0.5 * clean_rgb[under].mean(axis=1)).all()
    assert np.allclose(rgb[~under & (np.abs(t - crack.t) > 0.1)],
                       clean_rgb[~under & (np.abs(t - crack.t) > 0.1)])  # fmt: skip
