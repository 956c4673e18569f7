"""ResNet-18 with torchvision's layer names, so a torchvision state dict loads into it.

Written here because torchvision's wheel does not load beside the CPU torch build this project
pins. Options cover what LaneMap needs: more input channels (the pose net stacks two frames),
dilated last stages (output stride 8 for the lane detector's front view), narrower widths for
the CPU-sized ``tiny`` configs.
"""

from __future__ import annotations

import torch
from torch import nn


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int = 1, dilation: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, dilation, dilation, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, dilation, dilation, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """``forward`` returns the feature maps after the stem and after each of the four stages.

    ``widths`` are the stage channels (torchvision: 64, 128, 256, 512); ``dilate`` turns the
    striding of stages 3 and 4 into dilation 2 and 4 (output stride 8 instead of 32).
    """

    def __init__(self, in_channels: int = 3, widths=(64, 128, 256, 512), dilate: bool = False):
        super().__init__()
        self.widths = tuple(widths)
        self.conv1 = nn.Conv2d(in_channels, widths[0], 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(widths[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        strides = (1, 2, 1, 1) if dilate else (1, 2, 2, 2)
        dilations = (1, 1, 2, 4) if dilate else (1, 1, 1, 1)
        cin = widths[0]
        for i, (w, s, d) in enumerate(zip(widths, strides, dilations, strict=True), start=1):
            first_dilation = 1 if d == 1 else d // 2
            stage = nn.Sequential(BasicBlock(cin, w, s, first_dilation), BasicBlock(w, w, 1, d))
            setattr(self, f"layer{i}", stage)
            cin = w
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        stem = self.relu(self.bn1(self.conv1(x)))
        feats = [stem]
        x = self.maxpool(stem)
        for i in range(1, 5):
            x = getattr(self, f"layer{i}")(x)
            feats.append(x)
        return feats
