"""The ground truth agrees with what was rendered: lanes on paint, depth on the geometry,
GPS within its stated noise, the lane map under the per-frame lanes."""

import json

import numpy as np
from scipy.spatial import cKDTree

from geometry.geodesy import LocalENU
from geometry.openlane import cam_from_openlane_cam
from geometry.polyline import point_to_polyline_distance
from geometry.transforms import transform_points
from model.inference import read_frames
from sim.lane_truth import frame_lanes
from sim.markings import Markings
from sim.mesh import Material
from sim.renderer import Renderer


def _render(simulated, seg: int, k: int):
    plan = simulated.plans[seg]
    renderer = Renderer(simulated.world, simulated.request.supersample)
    time_s = float(plan.times[k])
    T_cam = plan.trajectory.T_enu_from_ego(time_s) @ plan.vehicle.T_ego_from_cam
    s_cam = plan.trajectory.station_at(time_s)
    d = plan.trajectory.direction
    frame = renderer.render(
        plan.vehicle.camera, T_cam, time_s, s_cam, d, plan.lighting, plan.noise_seed + k
    )
    return renderer, plan, T_cam, s_cam, d, frame


def _luma(rgb):
    return rgb.astype(float) @ [0.299, 0.587, 0.114]


def _apparent_width_px(lane, camera, T_enu_from_cam, markings):
    """Width in pixels, across the line's image direction, of a single stripe at each point.
    A stripe narrower than a pixel cannot be expected to cover the pixel its centre is in."""
    p = lane.points_cam
    d = np.gradient(p, axis=0)
    up = T_enu_from_cam[:3, :3].T @ [0.0, 0.0, 1.0]
    lateral = np.cross(d, up)
    lateral /= np.linalg.norm(lateral, axis=1, keepdims=True)
    hw = markings.half_width
    a, _ = camera.project(p - hw * lateral)
    b, _ = camera.project(p + hw * lateral)
    t0, _ = camera.project(p)
    t1, _ = camera.project(p + d)
    tangent = (t1 - t0) / np.linalg.norm(t1 - t0, axis=1, keepdims=True)
    across = b - a
    return np.abs(across[:, 0] * tangent[:, 1] - across[:, 1] * tangent[:, 0])


def test_lane_points_fall_on_painted_marking_pixels(simulated):
    markings = Markings(simulated.world.section, simulated.world.seed)
    on_paint, on_paint_near, brighter, total = 0, 0, 0, 0
    for seg in (0, 1):
        video, _ = read_frames(simulated.folders[seg] / "video.mp4")
        for k in range(0, 24, 4):
            _, plan, T_cam, s_cam, d, frame = _render(simulated, seg, k)
            t_veh = float(np.interp(plan.times[k], plan.trajectory.time, plan.trajectory.t))
            lanes = frame_lanes(
                simulated.world, plan.vehicle.camera, T_cam, s_cam, t_veh, d, frame.depth
            )
            written = json.loads((simulated.folders[seg] / "lanes" / f"{k:06d}.json").read_text())
            assert len(written["lane_lines"]) == len(lanes)
            luma = _luma(video[k])
            for lane, saved in zip(lanes, written["lane_lines"], strict=True):
                np.testing.assert_allclose(
                    cam_from_openlane_cam(saved["xyz"]), lane.points_cam, atol=1e-6
                )
                # Road edges have no paint; a double line's points lie between its stripes.
                if len(lane.line.stripes) != 1:
                    continue
                use = (
                    lane.visible
                    & markings.painted(lane.line, lane.s)
                    & (lane.points_cam[:, 2] < 60.0)
                )
                # Keep points away from dash ends, where a pixel straddles paint and asphalt.
                if lane.line.dashed:
                    u = np.mod(lane.s - markings.phase[lane.line.line_id], markings.period)
                    use &= (u > 0.4) & (u < simulated.world.section.dash_length - 0.4)
                use &= _apparent_width_px(lane, plan.vehicle.camera, T_cam, markings) >= 1.5
                iu = np.floor(lane.uv[use, 0]).astype(int)
                iv = np.floor(lane.uv[use, 1]).astype(int)
                paint = frame.label == Material.MARKING
                on_paint += paint[iv, iu].sum()
                # Where an oblique line is under a pixel wide, the paint may cover the
                # neighbouring pixel centre instead: allow one pixel of rounding.
                padded = np.pad(paint, 1)
                near = np.zeros(len(iu), dtype=bool)
                for dv, du in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)):
                    near |= padded[iv + 1 + dv, iu + 1 + du]
                on_paint_near += near.sum()
                total += use.sum()
                # In the decoded video, paint is brighter than asphalt 0.6 m beside it.
                side = lane.points_cam[use] + 0.6 * np.array([1.0, 0.0, 0.0])
                uv_side, _ = plan.vehicle.camera.project(side)
                ok = plan.vehicle.camera.in_image(uv_side)
                ju = np.floor(uv_side[ok, 0]).astype(int)
                jv = np.floor(uv_side[ok, 1]).astype(int)
                brighter += (luma[iv[ok], iu[ok]] > luma[jv, ju] + 10).sum()
    assert total > 50
    assert on_paint / total > 0.85, (on_paint, total)
    assert on_paint_near / total > 0.98, (on_paint_near, total)
    assert brighter / total > 0.8, (brighter, total)


def _ray_mesh_depth(vertices_cam, triangles, rays):
    """z-depth of the nearest triangle hit by each camera ray (Moller-Trumbore), inf if none."""
    v0, v1, v2 = (vertices_cam[triangles[:, i]] for i in range(3))
    e1, e2 = v1 - v0, v2 - v0
    best = np.full(len(rays), np.inf)
    for i, r in enumerate(rays):
        p = np.cross(r, e2)
        det = (e1 * p).sum(1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tvec = -v0
        u = (tvec * p).sum(1) * inv
        q = np.cross(tvec, e1)
        v = (q @ r) * inv
        t = (e2 * q).sum(1) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0.05)
        if hit.any():
            best[i] = (t[hit] * r[2]).min()
    return best


def test_depth_map_matches_ray_casting_the_geometry(simulated):
    renderer, plan, T_cam, s_cam, d, frame = _render(simulated, 0, 5)
    mesh = renderer.scene_mesh(T_cam, float(plan.times[5]), s_cam, d)
    verts = transform_points(np.linalg.inv(T_cam), mesh.vertices)
    cam = plan.vehicle.camera
    rng = np.random.default_rng(1)
    iv, iu = rng.integers(0, cam.height, 150), rng.integers(0, cam.width, 150)
    rays = cam.rays()[iv, iu]
    cast = _ray_mesh_depth(verts, mesh.triangles, rays)
    rendered = frame.depth[iv, iu]
    finite = np.isfinite(cast)
    assert (np.isfinite(rendered) == finite).mean() > 0.98
    both = finite & np.isfinite(rendered)
    agree = np.abs(cast[both] - rendered[both]) < 1e-3 * cast[both] + 1e-3
    assert both.sum() > 80 and agree.mean() > 0.98


def test_back_projected_road_pixels_lie_on_the_road_surface(simulated):
    _, plan, T_cam, _s_cam, _d, frame = _render(simulated, 1, 3)
    world, cam = simulated.world, plan.vehicle.camera
    road = (frame.label == Material.ASPHALT) & (frame.depth < 40)
    iv, iu = np.nonzero(road)
    uv = np.stack([iu + 0.5, iv + 0.5], axis=1)
    pts = transform_points(T_cam, cam.backproject(uv, frame.depth[iv, iu]))
    c = world.centreline
    nearest = cKDTree(np.stack([c.x, c.y], 1)).query(pts[:, :2])[1]
    h = c.heading[nearest]
    tangent = np.stack([np.cos(h), np.sin(h)], 1)
    normal = np.stack([-np.sin(h), np.cos(h)], 1)
    rel = pts[:, :2] - np.stack([c.x[nearest], c.y[nearest]], 1)
    s = c.s[nearest] + (rel * tangent).sum(1)
    t = (rel * normal).sum(1)
    surface = c.elevation_at(s) + world.section.surface_height(t)
    assert len(pts) > 10000
    assert np.percentile(np.abs(pts[:, 2] - surface), 99) < 0.02


def test_gps_fixes_lie_within_their_stated_noise(simulated):
    for folder, _plan in zip(simulated.folders, simulated.plans, strict=True):
        truth = json.loads((folder / "gps_truth.json").read_text())
        rows = np.loadtxt(folder / "gps.csv", delimiter=",", skiprows=1, ndmin=2)
        enu = simulated.world.enu.enu_from_geodetic(rows[:, 1], rows[:, 2], rows[:, 3])
        err = np.linalg.norm(enu[:, :2] - np.array(truth["true_enu"])[:, :2], axis=1)
        rx = truth["receiver"]
        good = ~np.array(truth["outlier"])
        bound = rx["bias_amplitude_m"] + 5 * rx["horizontal_sigma_m"]
        assert (err[good] <= bound).all()
        # The antenna truth is the camera position of poses.json, at the fix times.
        poses = json.loads((folder / "poses.json").read_text())["frames"]
        cam = np.array([np.array(p["T_enu_from_cam"])[:3, 3] for p in poses])
        times = np.array([p["t"] for p in poses])
        at = np.stack([np.interp(truth["t"], times, cam[:, i]) for i in range(3)], 1)
        np.testing.assert_allclose(at, truth["true_enu"], atol=0.3)


def test_frame_lanes_lie_on_the_world_lane_map(simulated):
    gj = json.loads((simulated.request.out / "map.geojson").read_text())
    origin = json.loads((simulated.folders[0] / "poses.json").read_text())["enu_origin"]
    enu = LocalENU(origin["lat"], origin["lon"], origin["h"])
    lines = {}
    for f in gj["features"]:
        lon, lat, h = np.array(f["geometry"]["coordinates"]).T
        lines[f["properties"]["lane_id"]] = enu.enu_from_geodetic(lat, lon, h)
    categories = {f["properties"]["category"] for f in gj["features"]}
    assert categories >= {1, 2, 20, 21, simulated.world.section.centre_style}
    poses = json.loads((simulated.folders[0] / "poses.json").read_text())["frames"]
    lanes = json.loads((simulated.folders[0] / "lanes" / "000007.json").read_text())
    T = np.array(poses[7]["T_enu_from_cam"])
    for lane in lanes["lane_lines"]:
        pts = transform_points(T, cam_from_openlane_cam(lane["xyz"]))
        dist = point_to_polyline_distance(pts, lines[lane["track_id"]])
        # Map vertices are 2 m apart: chords cut a 25 m bend by up to 2 cm.
        assert dist.max() < 0.03
