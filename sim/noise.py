"""Deterministic procedural noise, evaluated at world coordinates.

Textures in the simulator are functions of where a surface point is, never of the pixel or the
frame, so a point looks the same from every frame (what photometric self-supervision needs).
``footprint`` arguments are the size in metres of one pixel on the surface; octaves finer than
two pixels are faded out, which keeps distant texture from shimmering.
"""

from __future__ import annotations

import numpy as np

_M1, _M2 = np.uint32(0x8DA6B343), np.uint32(0xD8163841)


def _hash(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """Uniform [0, 1) value per integer lattice point (uint32 arithmetic wraps by design)."""
    with np.errstate(over="ignore"):
        return _mix(ix, iy, seed)


def _mix(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    salt = np.uint32((seed * 0xCB1AB31F) & 0xFFFFFFFF)
    h = ix.astype(np.uint32) * _M1 ^ iy.astype(np.uint32) * _M2 ^ salt
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    h *= np.uint32(0x297A2D39)
    h ^= h >> np.uint32(15)
    return h.astype(np.float32) * np.float32(1.0 / 4294967296.0)


def value_noise(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Smooth value noise in [0, 1) with unit lattice spacing."""
    x = np.asarray(x, dtype=np.float32)
    y = np.asarray(y, dtype=np.float32)
    fx, fy = np.floor(x), np.floor(y)
    ix, iy = fx.astype(np.int64), fy.astype(np.int64)
    tx, ty = x - fx, y - fy
    tx = tx * tx * (3.0 - 2.0 * tx)
    ty = ty * ty * (3.0 - 2.0 * ty)
    a = _hash(ix, iy, seed)
    b = _hash(ix + 1, iy, seed)
    c = _hash(ix, iy + 1, seed)
    d = _hash(ix + 1, iy + 1, seed)
    top = a + (b - a) * tx
    bottom = c + (d - c) * tx
    return top + (bottom - top) * ty


def fbm(
    x: np.ndarray,
    y: np.ndarray,
    seed: int,
    base_wavelength: float,
    octaves: int,
    footprint: np.ndarray | float = 0.0,
    gain: float = 0.5,
) -> np.ndarray:
    """Fractal noise centred on 0 (roughly in [-0.5, 0.5]) with the given coarsest wavelength (m).

    Each octave halves the wavelength; an octave whose wavelength is below twice the footprint
    contributes its mean (zero) instead, so the texture is band-limited per pixel.
    """
    out = np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape, dtype=np.float32)
    amp, wavelength, total = 1.0, base_wavelength, 0.0
    fp = np.asarray(footprint, dtype=np.float32)
    for k in range(octaves):
        weight = np.clip(wavelength / (2.0 * fp + 1e-6) - 1.0, 0.0, 1.0) if fp.any() else 1.0
        n = value_noise(x / wavelength, y / wavelength, seed + 7919 * k) - 0.5
        out += (amp * weight) * n
        total += amp
        amp *= gain
        wavelength *= 0.5
    return out / np.float32(total)
