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


#: Bounding-box sizes that triangles are grouped by. Powers of two: finer buckets waste fewer
#: tested pixels but cost more in per-group overhead, and measured slower.
_BUCKETS = 1 << np.arange(16)


def _bucket(n: np.ndarray) -> np.ndarray:
    return _BUCKETS[np.searchsorted(_BUCKETS, np.maximum(n, 1))]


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

    # Barycentric weights and 1/z are affine in screen space: l_i = a_i u + b_i v + c_i.
    inv_area = 1.0 / area
    j1, j2 = [1, 2, 0], [2, 0, 1]
    a = (ty[:, j1] - ty[:, j2]) * inv_area[:, None]
    b = (tx[:, j2] - tx[:, j1]) * inv_area[:, None]
    c = (tx[:, j1] * ty[:, j2] - tx[:, j2] * ty[:, j1]) * inv_area[:, None]
    iz_t = 1.0 / tz
    coef = np.stack([a, b, c], axis=-1)  # (T, 3 weights, 3 coefficients)
    coef_iz = (coef * iz_t[:, :, None]).sum(axis=1)  # 1/z as an affine function too
    coef32 = coef.astype(np.float32)
    coef_iz32 = coef_iz.astype(np.float32)

    gw, gh = _bucket(x1 - x0 + 1), _bucket(y1 - y0 + 1)
    key = gw * (1 << 20) + gh
    order = np.argsort(key, kind="stable")
    keys, starts = np.unique(key[order], return_index=True)
    bounds = np.append(starts, len(order))
    out_pix, out_iz, out_tri, out_w = [], [], [], []
    for g, k in enumerate(keys):
        members = order[bounds[g] : bounds[g + 1]]
        bw, bh = int(k >> 20), int(k & ((1 << 20) - 1))
        oy, ox = np.divmod(np.arange(bw * bh, dtype=np.int32), bw)
        step = max(1, _CHUNK // (bw * bh))
        for start in range(0, len(members), step):
            m = members[start : start + step]
            X = x0[m, None].astype(np.int32) + ox
            Y = y0[m, None].astype(np.int32) + oy
            U = X.astype(np.float32) + np.float32(0.5)
            V = Y.astype(np.float32) + np.float32(0.5)
            cm = coef32[m]
            l0 = cm[:, 0, 0, None] * U + cm[:, 0, 1, None] * V + cm[:, 0, 2, None]
            l1 = cm[:, 1, 0, None] * U + cm[:, 1, 1, None] * V + cm[:, 1, 2, None]
            inside = (l0 >= 0) & (l1 >= 0) & (l0 + l1 <= 1)
            inside &= (x1[m, None] >= X) & (y1[m, None] >= Y)
            r, col = np.nonzero(inside)
            if not len(r):
                continue
            mr = m[r]
            u, v = U[r, col], V[r, col]
            ci = coef_iz32[mr]
            iz = ci[:, 0] * u + ci[:, 1] * v + ci[:, 2]
            zt = iz_t[mr].astype(np.float32)
            w0 = l0[r, col] * zt[:, 0] / iz
            w1 = l1[r, col] * zt[:, 1] / iz
            out_pix.append(Y[r, col] * W + X[r, col])
            out_iz.append(iz)
            out_tri.append(idx[mr])
            out_w.append(np.stack([w0, w1], axis=1))
    tri_buf = np.full(H * W, -1, dtype=np.int64)
    bary = np.zeros((H * W, 3), dtype=np.float32)
    depth = np.full(H * W, np.inf, dtype=np.float32)
    if out_pix:
        pix = np.concatenate(out_pix)
        iz = np.concatenate(out_iz)
        best = np.zeros(H * W, dtype=np.float32)
        np.maximum.at(best, pix, iz)
        win = iz >= best[pix]
        pix, iz = pix[win], iz[win]
        tri_buf[pix] = np.concatenate(out_tri)[win]
        b = np.concatenate(out_w)[win]
        bary[pix, 0] = b[:, 0]
        bary[pix, 1] = b[:, 1]
        bary[pix, 2] = 1.0 - b[:, 0] - b[:, 1]
        depth[pix] = 1.0 / iz
    return Fragments(tri_buf.reshape(H, W), bary.reshape(H, W, 3), depth.reshape(H, W))
