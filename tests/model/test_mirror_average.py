import json

import numpy as np
import torch

from geometry.camera_file import camera_from_json
from model.inference import NetworkLaneDetector, read_frames
from model.lane_anchors import ANCHOR_Y, anchor_set
from model.lane_augment import MIRRORED_CATEGORIES, mirrored_camera
from model.lane_targets import CLASSES
from model.mirror_average import averaged, class_permutation, mirror_permutation


def test_every_anchor_has_its_mirror_image():
    anchors = anchor_set()
    perm = mirror_permutation(anchors)
    assert np.array_equal(perm[perm], np.arange(len(anchors)))  # an involution
    x, z = anchors.points(ANCHOR_Y)
    assert np.allclose(x[perm], -x) and np.allclose(z[perm], z)


def test_a_mirror_that_agrees_averages_to_the_frames_own_answer():
    rng = np.random.default_rng(0)
    anchors = anchor_set()
    perm = torch.from_numpy(mirror_permutation(anchors))
    M, N, C = len(anchors), len(ANCHOR_Y), CLASSES
    logits = torch.from_numpy(rng.normal(size=(M, C))).float()
    dx, dz, vis = (torch.from_numpy(rng.normal(size=(M, N))).float() for _ in range(3))
    cls = class_permutation(C)
    inv = torch.argsort(perm)
    # the mirrored pass sees each proposal at its twin anchor, x negated, sides swapped
    mirrored = (logits[inv][:, cls], -dx[inv], dz[inv], vis[inv])
    out = averaged(*(torch.stack([a, b]) for a, b in zip((logits, dx, dz, vis), mirrored)), perm)
    assert torch.allclose(out[0], torch.log_softmax(logits, -1), atol=1e-5)
    for got, want in zip(out[1:], (dx, dz, vis)):
        assert torch.allclose(got, want, atol=1e-6)


def test_left_and_right_categories_swap_and_the_camera_mirrors():
    perm = class_permutation(CLASSES)  # background + categories 1..20, kerbs folded into 20
    for a, b in MIRRORED_CATEGORIES.items():
        if max(a, b) < CLASSES:
            assert perm[a] == b
    assert perm[1] == 1 and perm[0] == 0 and perm[20] == 20  # one kerb class: no swap
    K = np.array([[300.0, 0, 120.0], [0, 300.0, 80.0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, 3] = [0.3, -1.5, 0.2]
    Km, Tm = mirrored_camera(K, T, 256)
    assert Km[0, 2] == 136.0 and Tm[0, 3] == -0.3 and Tm[1, 3] == -1.5
    ego = np.array([2.0, 20.0, 0.0, 1.0])  # a point right of the car ...
    u = (K @ (T @ ego)[:3])[0] / (K @ (T @ ego)[:3])[2]
    mirror = ego * [-1, 1, 1, 1]  # ... and its mirror image, seen in the flipped frame
    um = (Km @ (Tm @ mirror)[:3])[0] / (Km @ (Tm @ mirror)[:3])[2]
    assert np.isclose(um, 256 - u)


def test_the_averaged_network_sees_a_mirrored_frame_as_the_mirror_of_the_frame(corner):
    """Averaging a frame with its mirror is symmetric: the mirrored frame, seen through the
    mirrored camera, gives the mirror image of the frame's lanes (left and right swapped)."""
    camera = camera_from_json(json.loads((corner / "calibration.json").read_text()))
    frames, _ = read_frames(corner / "video.mp4")
    image = frames[30]
    w = image.shape[1]
    detector = NetworkLaneDetector(refine=False, extend=False, mirror=True)
    lanes = detector.detect(image, camera.K, camera.T_cam_from_ego)
    assert lanes
    Km, Tm = mirrored_camera(camera.K, camera.T_cam_from_ego, w)
    mirrored = detector.detect(np.ascontiguousarray(image[:, ::-1]), Km, Tm)
    assert len(mirrored) == len(lanes)

    def gap(a, b) -> float:  # over the distances both reach (a sample's visibility can differ)
        y, ia, ib = np.intersect1d(a.points[:, 1], b.points[:, 1], return_indices=True)
        if len(y) < 2:
            return np.inf
        pa, pb = a.points[ia], b.points[ib] * [-1.0, 1.0, 1.0]
        return float(np.max(np.abs(pa - pb) / (0.05 + 0.01 * np.abs(pa))))

    for a in lanes:
        b = min(mirrored, key=lambda m: gap(a, m))
        # equal but for the resizing to the network's 256 px, whose grid is not symmetric
        assert gap(a, b) <= 1.0 and abs(a.score - b.score) < 0.02
        want = MIRRORED_CATEGORIES.get(a.category, a.category)
        assert b.category == (20 if want == 21 else want)  # the network has one kerb class
    plain = NetworkLaneDetector(refine=False, extend=False).detect(
        image, camera.K, camera.T_cam_from_ego
    )
    assert plain and [d.score for d in plain] != [d.score for d in lanes]  # it did average
