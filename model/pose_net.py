"""The pose network with an intrinsics head (MT-SfMLearner's design, Gordon et al.'s head).

A ResNet-18 sees the target and source frames stacked (6 channels). Its decoder predicts the
relative pose as an axis-angle rotation and a translation in metres, and from the spatial mean
of its pre-activation features the intrinsics: focal lengths ``softplus(.) * [W, H]`` and
principal point ``(o + 0.5) * [W, H]``.

MT-SfMLearner scales the pose output by 0.01 so training starts near identity. Here the output
layer's weights start small instead (the same start) and the output is not scaled: with a
0.01 factor a 0.03 rad turn or a metric translation (about 1.5 m per 0.1 s pair, which the
GPS-to-scale loss asks for) lies a hundred times further from the start, which hundreds of
thousands of GPU iterations cover but a CPU budget does not. The translation's bias starts
with the source camera 1.5 m straight ahead (a dashcam looks where the car drives).

The network is always shown a pair in time order, the later frame as the source; a pair that
runs backwards (training's previous frame) is fed forwards and inverted (``PoseOutput.inverse``),
as Monodepth2 does. Fed both ways, the network could not learn the sign of the translation:
the GPS loss fixes only its length, and the per-pixel minimum over the two source frames lets
a translation that is right for one of them pass (measured on the first shipped checkpoint:
the same +z translation whichever way a pair was fed).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from model.camera_ops import se3_from_axis_angle
from model.resnet import ResNet18

FORWARD_PRIOR_M = 1.5  # initial distance driven along the optical axis per pair


@dataclass(frozen=True)
class PoseNetConfig:
    widths: tuple[int, int, int, int]
    decoder_width: int


@dataclass
class PoseOutput:
    """``T_source_from_target (B, 4, 4)``, its ``axis_angle``/``translation`` (B, 3) in metres
    once trained with the GPS scale loss, and ``K (B, 3, 3)`` in pixels of the input size."""

    T_source_from_target: torch.Tensor
    axis_angle: torch.Tensor
    translation: torch.Tensor
    K: torch.Tensor

    def inverse(self) -> PoseOutput:
        """The same motion the other way round (T_target_from_source), K unchanged."""
        R = self.T_source_from_target[:, :3, :3]
        t = -(R.transpose(1, 2) @ self.translation[..., None])[..., 0]
        return PoseOutput(se3_from_axis_angle(-self.axis_angle, t), -self.axis_angle, t, self.K)


class PoseNet(nn.Module):
    def __init__(self, cfg: PoseNetConfig):
        super().__init__()
        self.config = cfg
        self.encoder = ResNet18(in_channels=6, widths=cfg.widths)
        c = cfg.decoder_width
        self.squeeze = nn.Conv2d(cfg.widths[-1], c, 1)
        self.conv0 = nn.Conv2d(c, c, 3, padding=1)
        self.conv1 = nn.Conv2d(c, c, 3, padding=1)
        self.pose = nn.Conv2d(c, 6, 1)
        with torch.no_grad():
            self.pose.weight.mul_(0.01)
            # Source 1.5 m ahead: target-camera points come 1.5 m nearer in the source camera.
            self.pose.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, -FORWARD_PRIOR_M]))
        self.focal = nn.Linear(c, 2)
        self.offset = nn.Linear(c, 2, bias=False)

    def forward(self, target: torch.Tensor, source: torch.Tensor) -> PoseOutput:
        """Frames ``(B, 3, H, W)`` in [0, 1], ``source`` the later of the two; predicts the
        motion taking target-camera points into the source camera (the paper's T_t->s) and
        the camera's K."""
        B, _, H, W = target.shape
        x = torch.cat([target, source], 1)
        feat = self.encoder((x - 0.45) / 0.225)[-1]
        h = F.relu(self.squeeze(feat))
        h = F.relu(self.conv0(h))
        pre = self.conv1(h)
        motion = self.pose(F.relu(pre)).mean(dim=(2, 3))
        axis_angle, translation = motion[:, :3], motion[:, 3:]
        bottleneck = pre.mean(dim=(2, 3))
        size = torch.tensor([W, H], dtype=x.dtype, device=x.device)
        focal = F.softplus(self.focal(bottleneck)) * size
        centre = (self.offset(bottleneck) + 0.5) * size
        K = torch.zeros(B, 3, 3, dtype=x.dtype, device=x.device)
        K[:, 0, 0], K[:, 1, 1] = focal[:, 0], focal[:, 1]
        K[:, 0, 2], K[:, 1, 2] = centre[:, 0], centre[:, 1]
        K[:, 2, 2] = 1.0
        T = se3_from_axis_angle(axis_angle, translation)
        return PoseOutput(T, axis_angle, translation, K)


def pose_net_paper() -> PoseNetConfig:
    return PoseNetConfig(widths=(64, 128, 256, 512), decoder_width=256)


def pose_net_tiny() -> PoseNetConfig:
    return PoseNetConfig(widths=(16, 32, 64, 128), decoder_width=64)
