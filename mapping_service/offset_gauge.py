"""Where the fused map sits. With no surveyed reference, the fleet's average is the best
estimate of where the road is, and it should be so locally: ``local_gauge`` takes from each
traversal's offset the weighted mean offset of the traversals around it, so that the offsets
(not the map) carry the GPS errors."""

from __future__ import annotations

import numpy as np

#: The reach (m, a Gaussian's sigma) of the local average the offsets are centred on.
GAUGE_RADIUS_M = 60.0


def local_gauge(
    offsets: dict[str, np.ndarray], centres: dict[str, np.ndarray], weights: dict[str, float]
) -> dict[str, np.ndarray]:
    """The offsets less the Gaussian-weighted mean offset of the traversals around each (by
    the distance between their weighted centres)."""
    ids = sorted(weights)
    if not ids:
        return offsets
    c = np.array([centres[k] for k in ids])
    o = np.array([offsets[k] for k in ids])
    w = np.array([weights[k] for k in ids])
    d2 = ((c[:, None, :] - c[None, :, :]) ** 2).sum(-1)
    kernel = np.exp(-d2 / (2 * GAUGE_RADIUS_M**2)) * w[None, :]
    mean = kernel @ o / np.maximum(kernel.sum(1, keepdims=True), 1e-12)
    out = dict(offsets)
    for i, k in enumerate(ids):
        out[k] = o[i] - mean[i]
    return out
