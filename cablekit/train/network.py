"""CableNet: a small U-Net for per-pixel cable probability, trained from scratch.

Encoder at 1/2 ... 1/32 of the input size, additive skips, and a
sub-pixel head: the 1/2-resolution decoder predicts the 2 x 2 full-resolution
logits of each of its pixels (``PixelShuffle``), so the output has the input's
resolution and sharp boundaries without a full-resolution convolution. About
1 GFLOP at 640 x 480. Input ``(B, 3, H, W)`` float RGB in [0, 1] with ``H``,
``W`` multiples of 32; output ``(B, 1, H, W)`` probabilities (or logits).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

#: Input sizes must be multiples of this.
STRIDE = 32


@dataclass(frozen=True)
class NetConfig:
    """The network's size.

    Parameters
    ----------
    widths : tuple of 5 int
        Channel widths at 1/2, 1/4, 1/8, 1/16 and 1/32 of the input size.
    extra_blocks : tuple of 4 int
        3x3 convolution blocks added to the encoder stages at 1/4 ... 1/32, beyond
        each stage's two (depth where pixels are few, so it costs little time).
    """

    widths: tuple[int, int, int, int, int] = (16, 24, 40, 64, 96)
    extra_blocks: tuple[int, int, int, int] = (0, 0, 0, 0)


def conv_bn(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    """3x3 convolution, batch norm, ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class CableNet(nn.Module):
    """The network (see the module docstring)."""

    def __init__(self, config: NetConfig | None = None) -> None:
        super().__init__()
        self.config = config or NetConfig()
        w, extra = self.config.widths, self.config.extra_blocks
        self.stem = conv_bn(3, w[0], stride=2)
        self.down = nn.ModuleList(
            nn.Sequential(
                conv_bn(w[i], w[i + 1], stride=2),
                *(conv_bn(w[i + 1], w[i + 1]) for _ in range(1 + extra[i])),
            )
            for i in range(4)
        )
        self.context = conv_bn(w[4], w[4], dilation=2)
        self.lateral = nn.ModuleList(nn.Conv2d(w[i + 1], w[i], 1) for i in range(4))
        self.fuse = nn.ModuleList(conv_bn(w[i], w[i]) for i in range(4))
        self.head = nn.Conv2d(w[0], 4, 1)
        self.shuffle = nn.PixelShuffle(2)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, W)`` RGB in [0, 1] -> ``(B, 1, H, W)`` logits."""
        x = (x - 0.45) / 0.25
        skips = [self.stem(x)]
        for block in self.down:
            skips.append(block(skips[-1]))
        y = self.context(skips[-1])
        for i in (3, 2, 1, 0):
            up = F.interpolate(
                self.lateral[i](y), scale_factor=2.0, mode="bilinear", align_corners=False
            )
            y = self.fuse[i](up + skips[i])
        return self.shuffle(self.head(y))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, W)`` RGB in [0, 1] -> ``(B, 1, H, W)`` cable probability."""
        return torch.sigmoid(self.logits(x))


def conv_flops(model: CableNet, height: int, width: int) -> float:
    """Multiply-adds x 2 of the convolutions for one ``height x width`` image."""
    total = 0.0
    hooks = []

    def count(module: nn.Conv2d, _inp, out) -> None:
        nonlocal total
        k = module.kernel_size[0] * module.kernel_size[1] * module.in_channels // module.groups
        total += 2.0 * k * out.numel()

    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            hooks.append(m.register_forward_hook(count))
    with torch.no_grad():
        model.eval()(torch.zeros(1, 3, height, width))
    for h in hooks:
        h.remove()
    return total
