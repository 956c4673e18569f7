"""Renders RGB, metric depth and per-pixel labels of a world from one camera pose.

One geometric model (the triangle meshes) gives the image, the depth and the lane ground
truth, so they agree exactly. Supersampling renders ``supersample``² samples per pixel and
averages them in linear light.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from geometry.camera import PinholeCamera
from geometry.transforms import se3_inverse, transform_points
from sim.camera_effects import CameraEffects, apply_camera_effects
from sim.ground_mesh import VIEW_RANGE, ground_mesh
from sim.lens import Lens
from sim.markings import Markings
from sim.mesh import Material, Mesh, concatenate
from sim.raster import rasterize
from sim.shading import Sky, shade_ground, shade_objects
from sim.traffic import traffic_mesh
from sim.world import World

GROUND = (Material.ASPHALT, Material.CURB, Material.VERGE)
_LUT_SIZE = 4096
#: Linear light in [0, 1] to 8-bit display values (gamma 2.2), as a table: far cheaper than pow.
_SRGB_LUT = (np.linspace(0.0, 1.0, _LUT_SIZE, dtype=np.float32) ** (1 / 2.2) * 255.0).astype(
    np.float32
)


@dataclass(frozen=True)
class Lighting:
    sun: np.ndarray  # (3,) unit vector towards the sun, ENU
    ambient: float
    exposure: float  # mean exposure
    flicker: float  # relative amplitude of the slow exposure drift
    period_s: float
    phase: float

    def exposure_at(self, time_s: float) -> float:
        return self.exposure * (
            1.0 + self.flicker * np.sin(2 * np.pi * time_s / self.period_s + self.phase)
        )


def random_lighting(rng: np.random.Generator) -> Lighting:
    az, el = rng.uniform(-np.pi, np.pi), np.radians(rng.uniform(15.0, 65.0))
    sun = np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
    return Lighting(
        sun,
        float(rng.uniform(0.45, 0.65)),
        float(rng.uniform(0.9, 1.2)),
        float(rng.uniform(0.0, 0.08)),
        float(rng.uniform(8.0, 30.0)),
        float(rng.uniform(0, 2 * np.pi)),
    )


@dataclass
class RenderedFrame:
    rgb: np.ndarray  # (H, W, 3) uint8, sRGB
    depth: np.ndarray  # (H, W) float32, camera z in metres; inf where only sky is seen
    label: np.ndarray  # (H, W) uint8, sim.mesh.Material


class Renderer:
    def __init__(self, world: World, supersample: int = 2):
        self.world = world
        self.supersample = int(supersample)
        self.markings = Markings(world.section, world.seed)
        self.sky = Sky(world)
        sc = world.scenery
        self._scenery_centroids = sc.vertices[sc.triangles].mean(axis=1)
        self._rays: dict[PinholeCamera, np.ndarray] = {}
        #: Seconds spent in each stage of the last :meth:`render` (for the benchmark).
        self.last_timings: dict[str, float] = {}

    def _camera_rays(self, camera: PinholeCamera) -> np.ndarray:
        if camera not in self._rays:
            r = camera.rays().reshape(-1, 3)
            self._rays[camera] = r
        return self._rays[camera]

    def scene_mesh(
        self, T_enu_from_cam: np.ndarray, time_s: float, s_camera: float, direction: int
    ) -> Mesh:
        """Every triangle that may be seen from the camera at ``time_s`` (ENU)."""
        w = self.world
        rel = self._scenery_centroids - T_enu_from_cam[:3, 3]
        ahead = direction * (w.scenery_station - s_camera)
        # Only objects beside the meshed stretch of road: elsewhere their ground is not drawn.
        near = (ahead > -10.0) & (ahead < VIEW_RANGE) & (rel @ T_enu_from_cam[:3, 2] > -5.0)
        return concatenate(
            [
                ground_mesh(w, s_camera, direction),
                w.scenery.subset(near),
                traffic_mesh(w.traffic, w.centreline, time_s, s_camera, VIEW_RANGE),
            ]
        )

    def _road_footprints(self, s, rays, cos_inc, fp):
        """A pixel's footprint (m) along the road's lateral (t) and longitudinal (s) axes.

        On the surface the footprint is an ellipse, ``fp / cos_inc`` long along the ray's
        projection and ``fp`` wide across it; this measures that ellipse along each road axis.
        """
        c = self.world.centreline
        h = np.interp(s, c.s, c.heading).astype(np.float32)
        # The ground is close to level, so the ray's horizontal part stands in for its
        # projection onto the surface (normals only enter through cos_inc).
        rx, ry = rays[:, 0].astype(np.float32), rays[:, 1].astype(np.float32)
        cos_phi = np.abs(ry * np.cos(h) - rx * np.sin(h)) / np.maximum(np.hypot(rx, ry), 1e-6)
        sin_phi = np.sqrt(np.maximum(1.0 - cos_phi * cos_phi, 0.0))
        stretch = (1.0 / np.maximum(cos_inc, 0.02)).astype(np.float32)
        fp_t = fp * np.hypot(cos_phi * stretch, sin_phi)
        fp_s = fp * np.hypot(sin_phi * stretch, cos_phi)
        return fp_t.astype(np.float32), fp_s.astype(np.float32)

    def render(
        self,
        camera: PinholeCamera,
        T_enu_from_cam: np.ndarray,
        time_s: float,
        s_camera: float,
        direction: int,
        lighting: Lighting,
        noise_seed: int,
        lens: Lens | None = None,
        effects: CameraEffects | None = None,
    ) -> RenderedFrame:
        """The frame seen by ``camera``; with a ``lens``, through its radial distortion; with
        ``effects``, as that dashcam records it (``sim.camera_effects``)."""
        w = self.world
        ss = self.supersample
        pinhole = lens.canvas if lens is not None else camera
        cam = pinhole.scaled(ss)
        clock = time.perf_counter
        t0 = clock()
        mesh = self.scene_mesh(T_enu_from_cam, time_s, s_camera, direction)
        T_cam_from_enu = se3_inverse(T_enu_from_cam)
        t1 = clock()
        frags = rasterize(transform_points(T_cam_from_enu, mesh.vertices), mesh.triangles, cam)
        t2 = clock()

        tri = frags.tri.ravel()
        hit = tri >= 0
        rays_cam = self._camera_rays(cam)
        ray_len = np.linalg.norm(rays_cam, axis=1)
        rays_enu = (rays_cam / ray_len[:, None]) @ T_enu_from_cam[:3, :3].T
        linear = np.empty((tri.size, 3), np.float32)
        label = np.zeros(tri.size, np.uint8)
        linear[~hit] = self.sky.shade(rays_enu[~hit])

        th = tri[hit]
        b = frags.bary.reshape(-1, 3)[hit]
        corners = mesh.triangles[th]
        sv = mesh.surface.astype(np.float32)
        surf = (
            b[:, 0, None] * sv[corners[:, 0]]
            + b[:, 1, None] * sv[corners[:, 1]]
            + b[:, 2, None] * sv[corners[:, 2]]
        )
        normals = mesh.normals[th]
        ray_h = rays_enu[hit]
        cos_inc = np.einsum("ij,ij->i", normals, ray_h)
        normals[cos_inc > 0] *= -1.0
        cos_inc = np.abs(cos_inc)
        dist = frags.depth.ravel()[hit] * ray_len[hit]
        fp = (dist / cam.fx).astype(np.float32)
        fp_iso = fp / np.sqrt(np.maximum(cos_inc, 0.05)).astype(np.float32)
        mat = mesh.material[th]
        ground = np.isin(mat, GROUND)
        col = np.empty((len(th), 3), np.float32)
        lab = mat.copy()
        if ground.any():
            g = ground
            fp_t, fp_s = self._road_footprints(surf[g, 0], ray_h[g], cos_inc[g], fp[g])
            col[g], lab[g] = shade_ground(
                w, self.markings, mat[g], surf[g, 0], surf[g, 1], fp_t, fp_iso[g], fp_s
            )
        if (~ground).any():
            o = ~ground
            col[o] = shade_objects(w, mat[o], mesh.colour[th[o]], surf[o, 0], surf[o, 1], fp[o])
        light = lighting.ambient + (1.0 - lighting.ambient) * np.clip(normals @ lighting.sun, 0, 1)
        linear[hit] = col * light[:, None].astype(np.float32)
        label[hit] = lab

        t3 = clock()
        H, W = pinhole.height, pinhole.width
        linear = linear.reshape(H, ss, W, ss, 3).mean(axis=(1, 3))
        depth = frags.depth.reshape(H, ss, W, ss)
        # Depth and label are those of the sample nearest the pixel centre.
        centre = ss // 2
        depth = depth[:, centre, :, centre]
        label = label.reshape(H, ss, W, ss)[:, centre, :, centre]
        if lens is not None:
            linear = lens.distort_image(np.ascontiguousarray(linear))
            depth = lens.distort_image(np.ascontiguousarray(depth), nearest=True)
            label = lens.distort_image(np.ascontiguousarray(label), nearest=True)
        rng = np.random.default_rng(noise_seed)
        exposed = np.clip(linear * np.float32(lighting.exposure_at(time_s)), 0.0, 1.0)
        srgb = _SRGB_LUT[(exposed * (_LUT_SIZE - 1)).astype(np.int32)]
        if effects is not None:
            rgb, depth = apply_camera_effects(effects, srgb, depth, rng)
        else:
            srgb += rng.standard_normal(srgb.shape, dtype=np.float32) * np.float32(1.2)
            rgb = np.clip(np.rint(srgb), 0, 255).astype(np.uint8)
        t4 = clock()
        self.last_timings = {
            "mesh": t1 - t0,
            "raster": t2 - t1,
            "shade": t3 - t2,
            "finish": t4 - t3,
        }
        return RenderedFrame(rgb, depth.astype(np.float32), label)
