"""A vectorised triangle rasteriser with a depth buffer (numpy, no per-pixel Python loop).

Triangles are grouped by the size of their screen bounding boxes; each group is rasterised at
once by testing every pixel centre of every box against the three edge functions. The nearest
fragment per pixel wins (a z-buffer on 1/z). Barycentric weights are perspective-correct, so
attributes interpolate as they would on the 3-D surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.camera import PinholeCamera

NEAR = 0.05  # m: triangles with a vertex closer than this to the camera plane are dropped
_CHUNK = 1 << 21  # fragments tested per vectorised step


@dataclass
class Fragments:
    """What each pixel sees: ``tri`` (H, W) triangle index or -1, ``bary`` (H, W, 3)
    perspective-correct barycentric weights, ``depth`` (H, W) camera z in metres (inf: none)."""

    tri: np.ndarray
    bary: np.ndarray
    depth: np.ndarray


def _pow2_ceil(n: np.ndarray) -> np.ndarray:
    return (1 << np.ceil(np.log2(np.maximum(n, 1))).astype(np.int64)).astype(np.int64)


def rasterize(vertices_cam: np.ndarray, triangles: np.ndarray, camera: PinholeCamera) -> Fragments:
    """Rasterise ``triangles (T, 3)`` over camera-frame ``vertices_cam (V, 3)``."""
    W, H = camera.width, camera.height
    v = np.asarray(vertices_cam, dtype=np.float64)
    z = v[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        px = camera.fx * v[:, 0] / z + camera.cx
        py = camera.fy * v[:, 1] / z + camera.cy
    tri = np.asarray(triangles, dtype=np.int64)
    tz = z[tri]
    keep = (tz > NEAR).all(axis=1)
    tx, ty = px[tri], py[tri]
    x0 = np.ceil(tx.min(1) - 0.5)
    x1 = np.floor(tx.max(1) - 0.5)
    y0 = np.ceil(ty.min(1) - 0.5)
    y1 = np.floor(ty.max(1) - 0.5)
    keep &= (x1 >= 0) & (x0 <= W - 1) & (y1 >= 0) & (y0 <= H - 1) & (x1 >= x0) & (y1 >= y0)
    area = (tx[:, 1] - tx[:, 0]) * (ty[:, 2] - ty[:, 0]) - (tx[:, 2] - tx[:, 0]) * (
        ty[:, 1] - ty[:, 0]
    )
    keep &= np.abs(area) > 1e-9
    idx = np.nonzero(keep)[0]
    x0 = np.clip(x0[idx], 0, W - 1).astype(np.int64)
    x1 = np.clip(x1[idx], 0, W - 1).astype(np.int64)
    y0 = np.clip(y0[idx], 0, H - 1).astype(np.int64)
    y1 = np.clip(y1[idx], 0, H - 1).astype(np.int64)
    tx, ty, tz, area = tx[idx], ty[idx], tz[idx], area[idx]

    gw, gh = _pow2_ceil(x1 - x0 + 1), _pow2_ceil(y1 - y0 + 1)
    key = gw * (1 << 20) + gh
    out_pix, out_iz, out_tri, out_b = [], [], [], []
    for k in np.unique(key):
        members = np.nonzero(key == k)[0]
        bw, bh = int(k >> 20), int(k & ((1 << 20) - 1))
        oy, ox = np.divmod(np.arange(bw * bh), bw)
        step = max(1, _CHUNK // (bw * bh))
        for start in range(0, len(members), step):
            m = members[start : start + step]
            X = x0[m, None] + ox
            Y = y0[m, None] + oy
            inside = (x1[m, None] >= X) & (y1[m, None] >= Y)
            cx, cy = X + 0.5, Y + 0.5
            ax, ay = tx[m], ty[m]
            inv = 1.0 / area[m]
            # Barycentric weights from the edge functions, normalised by the signed area.
            l0 = (
                (ax[:, 1, None] - cx) * (ay[:, 2, None] - cy)
                - (ax[:, 2, None] - cx) * (ay[:, 1, None] - cy)
            ) * inv[:, None]
            l1 = (
                (ax[:, 2, None] - cx) * (ay[:, 0, None] - cy)
                - (ax[:, 0, None] - cx) * (ay[:, 2, None] - cy)
            ) * inv[:, None]
            l2 = 1.0 - l0 - l1
            inside &= (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
            r, c = np.nonzero(inside)
            if not len(r):
                continue
            l0, l1, l2 = l0[r, c], l1[r, c], l2[r, c]
            zz = tz[m][r]
            w0, w1, w2 = l0 / zz[:, 0], l1 / zz[:, 1], l2 / zz[:, 2]
            iz = w0 + w1 + w2
            out_pix.append(Y[r, c] * W + X[r, c])
            out_iz.append(iz)
            out_tri.append(idx[m][r])
            out_b.append(np.stack([w0 / iz, w1 / iz], axis=1))
    tri_buf = np.full(H * W, -1, dtype=np.int64)
    bary = np.zeros((H * W, 3), dtype=np.float32)
    depth = np.full(H * W, np.inf, dtype=np.float32)
    if out_pix:
        pix = np.concatenate(out_pix)
        iz = np.concatenate(out_iz)
        best = np.zeros(H * W)
        np.maximum.at(best, pix, iz)
        win = iz >= best[pix]
        pix, iz = pix[win], iz[win]
        tri_buf[pix] = np.concatenate(out_tri)[win]
        b = np.concatenate(out_b)[win]
        bary[pix, 0] = b[:, 0]
        bary[pix, 1] = b[:, 1]
        bary[pix, 2] = 1.0 - b[:, 0] - b[:, 1]
        depth[pix] = 1.0 / iz
    return Fragments(tri_buf.reshape(H, W), bary.reshape(H, W, 3), depth.reshape(H, W))
