"""The four networks: small, depthwise-separable, CPU-fast at inference.

* :class:`SegNet` - DeepLabv3+-style: MobileNet-like encoder, ASPP-lite, decoder with a
  stride-4 skip; logits at 1/4 of the input.
* :class:`DetNet` - SSD/MobileDet-style single-shot detector: the same kind of encoder,
  an FPN-lite merge and one default box per cell at strides 8 and 16; the graph decodes
  the boxes and emits a YOLOv8-layout ``(1, 4 + K, N)`` tensor (cx, cy, w, h in input
  pixels, sigmoid class scores), so semfuse's ``yolov8`` decoder runs the NMS.
* :class:`LidarNet` - SalsaNext-style range-image segmenter: residual dilated context
  blocks, two down/up stages with skips, logits at the full 64 x 512. It and the building
  blocks (:func:`cbr`, :class:`DSConv`) live in ``semfuse_cli.adaptation.net``, which
  ``semfuse adapt`` fine-tunes: one definition of the bundled LiDAR network.

Example::

    net = SegNet(num_classes=15)
    logits = net(torch.zeros(1, 3, 192, 320))  # (1, 15, 48, 80)
"""

from __future__ import annotations

import torch
from torch import nn

from semfuse_cli.adaptation.net import DSConv, LidarNet, cbr, upsample_to

__all__ = ["DSConv", "DetNet", "ExportWrapper", "LidarNet", "SegNet", "cbr"]


def _up(x: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    return upsample_to(x, ref)


class SegNet(nn.Module):
    """DeepLabv3+-lite for RGB (input ``(1, 3, H, W)``, H and W multiples of 16)."""

    def __init__(self, num_classes: int, in_ch: int = 3) -> None:
        super().__init__()
        self.stem = cbr(in_ch, 16, 3, 2)  # /2
        self.s4 = nn.Sequential(DSConv(16, 24, 2), DSConv(24, 24))  # /4
        self.s8 = nn.Sequential(DSConv(24, 48, 2), DSConv(48, 48))  # /8
        self.s16 = nn.Sequential(DSConv(48, 64, 2), DSConv(64, 64), DSConv(64, 64, d=2))  # /16
        # ASPP-lite: 1x1, a dilated depthwise-separable branch, image pooling
        self.aspp1 = cbr(64, 48, 1)
        self.aspp2 = nn.Sequential(DSConv(64, 64, d=4), cbr(64, 48, 1))
        self.pool = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Conv2d(64, 48, 1), nn.ReLU())
        self.project = cbr(48 * 3, 64, 1)
        self.skip = cbr(24, 24, 1)
        self.dec = nn.Sequential(DSConv(64 + 24, 48), DSConv(48, 48))
        self.head = nn.Conv2d(48, num_classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f4 = self.s4(self.stem(x))
        f16 = self.s16(self.s8(f4))
        pooled = self.pool(f16).expand(-1, -1, f16.shape[2], f16.shape[3])
        a = self.project(torch.cat([self.aspp1(f16), self.aspp2(f16), pooled], 1))
        y = torch.cat([_up(a, f4), self.skip(f4)], 1)
        out: torch.Tensor = self.head(self.dec(y))
        return out


class DetNet(nn.Module):
    """Single-shot detector; ``forward`` returns raw ``(B, N, 4 + K)`` head outputs,
    :meth:`decode` the YOLOv8-layout export tensor."""

    STRIDES = (8, 16)
    ANCHORS = (24.0, 64.0)  # default box side per level, input pixels

    def __init__(self, num_classes: int, in_ch: int, height: int, width: int) -> None:
        super().__init__()
        self.k = num_classes
        self.stem = cbr(in_ch, 16, 3, 2)
        self.s4 = nn.Sequential(DSConv(16, 24, 2), DSConv(24, 24))
        self.s8 = nn.Sequential(DSConv(24, 48, 2), DSConv(48, 48))
        self.s16 = nn.Sequential(DSConv(48, 64, 2), DSConv(64, 64), DSConv(64, 64, d=2))
        self.lat8 = cbr(48, 48, 1)
        self.lat16 = cbr(64, 48, 1)
        # creation order as in nn.Sequential(DSConv, Conv2d) twice: the seeded init depends on it
        dw8, last8 = DSConv(48, 48), nn.Conv2d(48, 4 + num_classes, 1)
        dw16, last16 = DSConv(48, 48), nn.Conv2d(48, 4 + num_classes, 1)
        for last in (last8, last16):
            bias = last.bias
            assert bias is not None
            nn.init.constant_(bias[4:], -4.6)  # class prior 1 %
        self.head8 = nn.Sequential(dw8, last8)
        self.head16 = nn.Sequential(dw16, last16)
        cells, anchors = [], []
        for s, a in zip(self.STRIDES, self.ANCHORS, strict=True):
            gy, gx = torch.meshgrid(
                torch.arange(height // s), torch.arange(width // s), indexing="ij"
            )
            centre = torch.stack([gx.reshape(-1) + 0.5, gy.reshape(-1) + 0.5], 1) * s
            cells.append(torch.cat([centre, torch.full_like(centre[:, :1], float(s))], 1))
            anchors.append(torch.full((centre.shape[0],), a))
        self.register_buffer("cells", torch.cat(cells))  # (N, 3): cx, cy, stride
        self.register_buffer("anchors", torch.cat(anchors))  # (N,)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f8 = self.s8(self.s4(self.stem(x)))
        f16 = self.s16(f8)
        p16 = self.lat16(f16)
        p8 = self.lat8(f8) + _up(p16, f8)
        outs = [self.head8(p8), self.head16(p16)]
        return torch.cat([o.flatten(2) for o in outs], 2).transpose(1, 2)  # (B, N, 4 + K)

    def boxes(self, raw: torch.Tensor) -> torch.Tensor:
        """``(B, N, 4)`` cx, cy, w, h in input pixels from the raw regression."""
        cells, anchors = self.get_buffer("cells"), self.get_buffer("anchors")
        cxy = cells[:, :2] + raw[..., :2].clamp(-4, 4) * cells[:, 2:3]
        wh = anchors[:, None] * torch.exp(raw[..., 2:4].clamp(-5, 3))
        return torch.cat([cxy, wh], -1)

    def export_forward(self, x: torch.Tensor) -> torch.Tensor:
        raw = self.forward(x)
        out = torch.cat([self.boxes(raw), torch.sigmoid(raw[..., 4:])], -1)
        return out.transpose(1, 2)  # (B, 4 + K, N)


class ExportWrapper(nn.Module):
    """Wraps a DetNet so that ``forward`` is its export graph."""

    def __init__(self, net: DetNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net.export_forward(x)
