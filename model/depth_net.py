"""The Lite-Mono depth network: a CNN-attention encoder and a three-scale disparity decoder.

Encoder: a convolutional stem to 1/4 resolution, then three stages at 1/4, 1/8 and 1/16, each
made of Consecutive Dilated Convolution blocks (CDC: depthwise dilated 3x3, LayerNorm,
pointwise MLP x6 with GELU, layer scale) ending in one Local-Global Features Interaction block
(LGFI: cross-covariance attention over channels, then an MLP). Between stages a strided 3x3
convolution sees the stage's input, its output and the image pooled to that size.

Lite-Mono defines dilations only for two input sizes; the dilation pattern here does not depend
on the input size, so any height and width divisible by 32 works.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

MIN_DEPTH, MAX_DEPTH = 0.1, 80.0  # metres, as the Depth3DLane paper uses
INITIAL_DISPARITY_LOGIT = -5.2  # depth_from_disparity(sigmoid(-5.2)) is about 15 m


@dataclass(frozen=True)
class DepthNetConfig:
    dims: tuple[int, int, int]
    depths: tuple[int, int, int]  # blocks per stage, the last of each being an LGFI
    heads: int = 8
    drop_path: float = 0.2


def dilations(depth: int, stage: int) -> list[int]:
    """Dilations of the CDC blocks of one stage, Lite-Mono's 192x640 pattern."""
    pattern = [1, 2, 3] if stage < 2 or depth <= 4 else [1, 2, 3, 1, 2, 3, 2, 4, 6]
    n = depth - 1
    return [pattern[i % len(pattern)] for i in range(n)]


def _drop_path(x: torch.Tensor, p: float, training: bool) -> torch.Tensor:
    if p == 0.0 or not training:
        return x
    keep = x.new_empty((x.shape[0],) + (1,) * (x.ndim - 1)).bernoulli_(1 - p)
    return x * keep / (1 - p)


class CDCBlock(nn.Module):
    def __init__(self, dim: int, dilation: int, drop_path: float):
        super().__init__()
        self.dwconv = nn.Conv2d(dim, dim, 3, padding=dilation, dilation=dilation, groups=dim)
        self.norm = nn.LayerNorm(dim, eps=1e-6)
        self.pw1 = nn.Linear(dim, 6 * dim)
        self.pw2 = nn.Linear(6 * dim, dim)
        self.gamma = nn.Parameter(1e-6 * torch.ones(dim))
        self.drop_path = drop_path

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.dwconv(x).permute(0, 2, 3, 1)
        y = self.gamma * self.pw2(F.gelu(self.pw1(self.norm(y))))
        return x + _drop_path(y.permute(0, 3, 1, 2), self.drop_path, self.training)


class FourierPositions(nn.Module):
    """Sinusoidal features of normalised pixel positions, projected to ``dim`` channels."""

    def __init__(self, dim: int, hidden: int = 32):
        super().__init__()
        self.hidden = hidden
        self.proj = nn.Conv2d(4 * hidden, dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, _, H, W = x.shape
        ys = torch.linspace(0, 1, H, device=x.device).view(H, 1).expand(H, W)
        xs = torch.linspace(0, 1, W, device=x.device).view(1, W).expand(H, W)
        freq = 2 * math.pi * torch.arange(1, self.hidden + 1, device=x.device, dtype=x.dtype)
        parts = [f(c[None] * freq.view(-1, 1, 1)) for c in (ys, xs) for f in (torch.sin, torch.cos)]
        return self.proj(torch.cat(parts, 0)[None].expand(B, -1, -1, -1))


class XCA(nn.Module):
    """Cross-covariance attention: heads attend across channels, linear in the pixel count."""

    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.temperature = nn.Parameter(torch.ones(heads, 1, 1))
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:  # (B, N, C)
        B, N, C = tokens.shape
        qkv = self.qkv(tokens).reshape(B, N, 3, self.heads, C // self.heads).permute(2, 0, 3, 4, 1)
        q, k, v = F.normalize(qkv[0], dim=-1), F.normalize(qkv[1], dim=-1), qkv[2]
        attn = (q @ k.transpose(-2, -1) * self.temperature).softmax(dim=-1)  # (B, h, d, d)
        out = (attn @ v).permute(0, 3, 1, 2).reshape(B, N, C)
        return self.proj(out)


class LGFIBlock(nn.Module):
    def __init__(self, dim: int, heads: int, drop_path: float, positional: bool):
        super().__init__()
        self.pos = FourierPositions(dim) if positional else None
        self.norm_xca = nn.LayerNorm(dim, eps=1e-6)
        self.xca = XCA(dim, heads)
        self.gamma_xca = nn.Parameter(1e-6 * torch.ones(dim))
        self.norm = nn.LayerNorm(dim, eps=1e-6)
        self.pw1 = nn.Linear(dim, 6 * dim)
        self.pw2 = nn.Linear(6 * dim, dim)
        self.gamma = nn.Parameter(1e-6 * torch.ones(dim))
        self.drop_path = drop_path

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        if self.pos is not None:
            x = x + self.pos(x)
        t = x.flatten(2).transpose(1, 2)
        t = t + self.gamma_xca * self.xca(self.norm_xca(t))
        y = self.gamma * self.pw2(F.gelu(self.pw1(self.norm(t))))
        t = t + _drop_path(y, self.drop_path, self.training)
        return t.transpose(1, 2).reshape(B, C, H, W)


def _conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1), nn.BatchNorm2d(cout), nn.GELU())


class LiteMonoEncoder(nn.Module):
    def __init__(self, cfg: DepthNetConfig):
        super().__init__()
        d = cfg.dims
        self.stem = nn.Sequential(_conv_bn(3, d[0], 2), _conv_bn(d[0], d[0]), _conv_bn(d[0], d[0]))
        self.stem_down = nn.Conv2d(d[0] + 3, d[0], 3, 2, 1)
        self.downs = nn.ModuleList(nn.Conv2d(2 * d[i] + 3, d[i + 1], 3, 2, 1) for i in range(2))
        rates = torch.linspace(0, cfg.drop_path, sum(cfg.depths)).tolist()
        self.stages = nn.ModuleList()
        k = 0
        for s, (dim, depth) in enumerate(zip(d, cfg.depths, strict=True)):
            blocks = [CDCBlock(dim, r, rates[k + i]) for i, r in enumerate(dilations(depth, s))]
            blocks.append(LGFIBlock(dim, cfg.heads, rates[k + depth - 1], positional=s == 0))
            self.stages.append(nn.Sequential(*blocks))
            k += depth

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        """``image (B, 3, H, W)`` in [0, 1] -> features at 1/4, 1/8 and 1/16 resolution."""
        x = (image - 0.45) / 0.225
        pooled = [F.avg_pool2d(x, 2 ** (i + 1)) for i in range(4)]  # 1/2 .. 1/16
        x = self.stem_down(torch.cat([self.stem(x), pooled[0]], 1))
        feats = []
        for s, stage in enumerate(self.stages):
            y = stage(x)
            feats.append(y)
            if s < 2:
                x = self.downs[s](torch.cat([x, y, pooled[s + 1]], 1))
        return feats


class _ConvELU(nn.Sequential):
    def __init__(self, cin: int, cout: int):
        super().__init__(nn.ReflectionPad2d(1), nn.Conv2d(cin, cout, 3), nn.ELU(inplace=True))


class DepthDecoder(nn.Module):
    """Sigmoid disparities at full, 1/2 and 1/4 resolution (scales 0, 1, 2)."""

    def __init__(self, enc: tuple[int, int, int]):
        super().__init__()
        dec = [c // 2 for c in enc]
        self.up0 = nn.ModuleList()
        self.up1 = nn.ModuleList()
        self.disp = nn.ModuleList()
        for i in range(3):
            cin = enc[-1] if i == 2 else dec[i + 1]
            self.up0.append(_ConvELU(cin, dec[i]))
            self.up1.append(_ConvELU(dec[i] + (enc[i - 1] if i > 0 else 0), dec[i]))
            head = nn.Conv2d(dec[i], 1, 3)
            # Start with the scene about 15 m away (sigmoid 0.005) rather than Monodepth2's
            # 0.2 m: the pose net starts at metric forward motion (see pose_net), and depth
            # that far off that motion makes every warp miss, so nothing would be learnt.
            nn.init.constant_(head.bias, INITIAL_DISPARITY_LOGIT)
            self.disp.append(nn.Sequential(nn.ReflectionPad2d(1), head))

    def forward(self, feats: list[torch.Tensor]) -> list[torch.Tensor]:
        x = feats[-1]
        out: list[torch.Tensor] = [None, None, None]  # type: ignore[list-item]
        for i in (2, 1, 0):
            x = F.interpolate(self.up0[i](x), scale_factor=2, mode="nearest")
            if i > 0:
                x = torch.cat([x, feats[i - 1]], 1)
            x = self.up1[i](x)
            disp = F.interpolate(
                self.disp[i](x), scale_factor=2, mode="bilinear", align_corners=False
            )
            out[i] = torch.sigmoid(disp)
        return out


def depth_from_disparity(disp: torch.Tensor) -> torch.Tensor:
    """Metric depth (m) of a sigmoid disparity, between MIN_DEPTH and MAX_DEPTH."""
    lo, hi = 1.0 / MAX_DEPTH, 1.0 / MIN_DEPTH
    return 1.0 / (lo + (hi - lo) * disp)


def metric_depth(
    depth_net: nn.Module, image: torch.Tensor, size: tuple[int, int] | None = None
) -> torch.Tensor:
    """Metres ``(B, 1, H, W)`` for ``image (B, 3, H, W)``, the network run at ``size`` = (W,
    H), the size it was trained at (its depth cues are the image's scale; default the image's
    own), and its full-scale depth resized to the image's own size."""
    H, W = image.shape[-2:]
    if size is None or tuple(size) == (W, H):
        return depth_from_disparity(depth_net(image)[0])
    small = nn.functional.interpolate(image, size=(size[1], size[0]), mode="area")
    depth = depth_from_disparity(depth_net(small)[0])
    return nn.functional.interpolate(depth, size=(H, W), mode="bilinear", align_corners=False)


class DepthNet(nn.Module):
    def __init__(self, cfg: DepthNetConfig):
        super().__init__()
        self.config = cfg
        self.encoder = LiteMonoEncoder(cfg)
        self.decoder = DepthDecoder(cfg.dims)

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        """``image (B, 3, H, W)`` in [0, 1], H and W divisible by 32 -> disparities
        ``[(B, 1, H, W), (B, 1, H/2, W/2), (B, 1, H/4, W/4)]`` in (0, 1)."""
        if image.shape[-1] % 32 or image.shape[-2] % 32:
            raise ValueError(
                f"input height and width must be divisible by 32, got {tuple(image.shape[-2:])}"
            )
        return self.decoder(self.encoder(image))


def lite_mono_paper() -> DepthNetConfig:
    """Lite-Mono as the paper uses it (dims 48/80/128, 4/4/10 blocks, about 3.1 M weights)."""
    return DepthNetConfig(dims=(48, 80, 128), depths=(4, 4, 10))


def lite_mono_tiny() -> DepthNetConfig:
    """Narrow and shallow, for training on two CPU cores."""
    return DepthNetConfig(dims=(16, 32, 64), depths=(2, 2, 3), heads=4, drop_path=0.0)
