"""PointPillars' pillar feature net and scatter, for the bird's-eye-view pathway.

The ground (ego x across, y forward) is cut into square pillars; each point is described by
its own features plus its offset from its pillar's mean point and from the pillar's centre
(PointPillars' decoration), passed through a linear layer, batch norm and ReLU, and max-pooled
per pillar onto the canvas ``(B, C, ny, nx)`` (columns along x, rows along y, as
PointPillars' scatter lays it). PointPillars caps a pillar at a fixed number of points to
build dense tensors; here the pooling is a scatter over all points, which needs no cap and
drops nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class PillarGrid:
    x_range: tuple[float, float]  # metres across (ego x)
    y_range: tuple[float, float]  # metres ahead (ego y)
    z_range: tuple[float, float]  # points outside these heights are dropped
    pillar_m: float

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx)."""
        ny = round((self.y_range[1] - self.y_range[0]) / self.pillar_m)
        nx = round((self.x_range[1] - self.x_range[0]) / self.pillar_m)
        return ny, nx


class PillarFeatureNet(nn.Module):
    def __init__(self, grid: PillarGrid, in_features: int, channels: int):
        super().__init__()
        self.grid = grid
        self.linear = nn.Linear(in_features + 5, channels, bias=False)
        self.norm = nn.BatchNorm1d(channels)
        self.channels = channels

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """``points (B, P, F)`` with ego x, y, z first; returns the canvas ``(B, C, ny, nx)``."""
        g = self.grid
        B, P, _ = points.shape
        ny, nx = g.shape
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        col = torch.floor((x - g.x_range[0]) / g.pillar_m).long()
        row = torch.floor((y - g.y_range[0]) / g.pillar_m).long()
        inside = (col >= 0) & (col < nx) & (row >= 0) & (row < ny)
        inside &= (z >= g.z_range[0]) & (z <= g.z_range[1]) & torch.isfinite(points).all(-1)
        batch = torch.arange(B, device=points.device)[:, None].expand(B, P)
        cell = ((batch * ny + row) * nx + col)[inside]  # flat pillar index of each kept point
        kept = points[inside]
        n_cells = B * ny * nx
        count = torch.zeros(n_cells, device=points.device).index_add_(
            0, cell, torch.ones_like(cell, dtype=points.dtype)
        )
        total = torch.zeros(n_cells, 3, dtype=points.dtype, device=points.device)
        mean = total.index_add_(0, cell, kept[:, :3])[cell] / count[cell, None]
        centre = torch.stack(
            [
                g.x_range[0] + (col[inside] + 0.5) * g.pillar_m,
                g.y_range[0] + (row[inside] + 0.5) * g.pillar_m,
            ],
            1,
        ).to(points)
        decorated = torch.cat([kept, kept[:, :3] - mean, kept[:, :2] - centre], 1)
        feat = torch.relu(self.norm(self.linear(decorated)))
        canvas = torch.zeros(n_cells, self.channels, dtype=feat.dtype, device=feat.device)
        index = cell[:, None].expand(-1, self.channels)
        canvas = canvas.scatter_reduce(0, index, feat, reduce="amax", include_self=True)
        return canvas.view(B, ny, nx, self.channels).permute(0, 3, 1, 2)
