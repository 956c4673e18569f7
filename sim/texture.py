"""Mip-mapped, tileable procedural textures sampled at surface coordinates.

A texture is made once per world from fractal noise and then sampled per pixel with trilinear
filtering: the mip level follows the pixel's footprint on the surface, which is the cheap,
standard way to keep distant texture from aliasing.
"""

from __future__ import annotations

import numpy as np

from sim.noise import value_noise


def _tileable_fbm(size: int, seed: int, octaves: int, gain: float) -> np.ndarray:
    """``(size, size)`` fractal noise that wraps around at its edges, roughly in [-0.5, 0.5]."""
    j, i = np.meshgrid(np.arange(size, dtype=np.float32), np.arange(size, dtype=np.float32))
    out = np.zeros((size, size), dtype=np.float32)
    amp, total, cells = 1.0, 0.0, 4
    for k in range(octaves):
        if cells > size:
            break
        period = size / cells
        x, y = j / period, i / period
        # Wrap the lattice so the noise tiles: blend the sample with its shifted copies.
        a = value_noise(x, y, seed + k)
        b = value_noise(x - cells, y, seed + k)
        c = value_noise(x, y - cells, seed + k)
        d = value_noise(x - cells, y - cells, seed + k)
        wx, wy = j / size, i / size
        n = (a * (1 - wx) + b * wx) * (1 - wy) + (c * (1 - wx) + d * wx) * wy
        out += amp * (n - 0.5)
        total += amp
        amp *= gain
        cells *= 2
    return out / np.float32(total) * 2.0


class MipTexture:
    """A square tileable scalar texture with ``texel`` metres per texel and a mip pyramid."""

    def __init__(self, size: int, texel: float, seed: int, octaves: int = 8, gain: float = 0.55):
        if size & (size - 1):
            raise ValueError("texture size must be a power of two")
        base = _tileable_fbm(size, seed, octaves, gain)
        self.texel = float(texel)
        self.levels = [base]
        while self.levels[-1].shape[0] > 4:
            t = self.levels[-1]
            self.levels.append(
                0.25 * (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2])
            )
        # All levels, each padded by one wrapped row and column, in one flat array, so one
        # gather serves pixels of any level without masks or a modulo on the +1 neighbour.
        padded = [np.pad(t, ((0, 1), (0, 1)), mode="wrap").ravel() for t in self.levels]
        self._flat = np.concatenate(padded).astype(np.float32)
        self._offset = np.cumsum([0] + [p.size for p in padded[:-1]]).astype(np.int32)
        self._size = np.array([t.shape[0] for t in self.levels], dtype=np.int32)
        self._inv_scale = np.array(
            [1.0 / (self.texel * (1 << k)) for k in range(len(self.levels))], np.float32
        )

    def _bilinear(self, level: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        size = self._size[level]
        inv_scale = self._inv_scale[level]
        x = u * inv_scale - np.float32(0.5)
        y = v * inv_scale - np.float32(0.5)
        fx, fy = np.floor(x), np.floor(y)
        tx, ty = x - fx, y - fy
        wrap = size - 1  # sizes are powers of two: wrapping is a bit mask
        ix = fx.astype(np.int32) & wrap
        iy = fy.astype(np.int32) & wrap
        stride = size + 1
        i00 = self._offset[level] + iy * stride + ix
        flat = self._flat
        a, b = flat[i00], flat[i00 + 1]
        c, d = flat[i00 + stride], flat[i00 + stride + 1]
        top = a + (b - a) * tx
        return top + (c + (d - c) * tx - top) * ty

    def sample(
        self, u: np.ndarray, v: np.ndarray, footprint: np.ndarray, trilinear: bool = True
    ) -> np.ndarray:
        """Texture value at surface coordinates (u, v) in metres, filtered to ``footprint`` (m).

        ``trilinear=False`` reads only the nearest mip level: half the cost, for textures that
        are mostly magnified (footprint below a texel) where the levels barely differ.
        """
        u = np.asarray(u, dtype=np.float32)
        v = np.asarray(v, dtype=np.float32)
        fp = np.maximum(np.asarray(footprint, dtype=np.float32), np.float32(1e-6))
        lod = np.clip(np.log2(fp / np.float32(self.texel)), 0.0, len(self.levels) - 1.001)
        lod = np.broadcast_to(lod, u.shape)
        if not trilinear:
            return self._bilinear(np.rint(lod).astype(np.int32), u, v)
        base = lod.astype(np.int32)
        frac = lod - base.astype(np.float32)
        lo = self._bilinear(base, u, v)
        hi = self._bilinear(base + 1, u, v)
        return lo + (hi - lo) * frac
