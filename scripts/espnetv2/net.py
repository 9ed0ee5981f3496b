"""The ESPNetv2 segmentation network (s = 2.0), module for module as EdgeNets names them, so
``load_state_dict(torch.load(espnetv2_s_2.0_city_1024x512.pth), strict=True)`` fills every
tensor.

Encoder: a stride-2 CBR, then down-samplers (average pool beside a strided EESP block, plus
a reinforcement branch from the down-pooled image) and EESP blocks (reduce with a grouped
1x1, four depth-wise 3x3 branches of rising dilation summed hierarchically, a grouped 1x1
expansion, a residual). Decoder: an efficient pyramid pool per level (one depth-wise 3x3 at
five scales of the projected map), each level merged with the encoder's skip through a
sigmoid-gated grouped 3x3 (EfficientPWConv).

Two departures from EdgeNets' code, both exact for a fixed input size: adaptive average
pooling is written per axis with PyTorch's bins (ONNX has no adaptive pooling to sizes
that do not divide the input),
and :meth:`ESPNetv2Seg.forward` returns the logits at 1/2 of the input, before EdgeNets'
final align-corners resize to the input size (the consumer resizes them once to its own
resolution). Height and width must be multiples of 16: the decoder doubles each level and
adds the encoder's.

Example::

    net = ESPNetv2Seg().eval()
    net.load_state_dict(torch.load(path, map_location="cpu"), strict=True)
    logits = net(torch.zeros(1, 3, 256, 512))  # (1, 20, 128, 256); channel 19 is void
"""

from __future__ import annotations

import copy
import math

import torch
import torch.nn.functional as F  # noqa: N812 - the usual name
from torch import nn

CHANNELS = (32, 128, 256, 512)  # s = 2.0: level 1..4 outputs
REPEATS = (3, 7)  # EESP blocks after the level-3 and level-4 down-samplers
RECEPTIVE_LIMITS = (13, 11, 9, 7)  # per level; a branch's kernel 3 + 2 i beyond it falls to 3
BRANCHES = 4
REINFORCEMENT = 3  # channels of the image reinforcement branch
PYRAMID_SCALES = (2.0, 1.5, 1.0, 0.5, 0.1)
NUM_CLASSES = 20  # Cityscapes' 19 trainIds, then void


def _bins(size_in: int, size_out: int) -> list[tuple[int, int]]:
    """PyTorch's adaptive-pooling bins: ``floor(i n / o) .. ceil((i + 1) n / o)``."""
    return [
        ((i * size_in) // size_out, -((-(i + 1) * size_in) // size_out)) for i in range(size_out)
    ]


def _pool_axis(x: torch.Tensor, axis: int, size_out: int) -> torch.Tensor:
    """Adaptive average pooling along ``axis`` (2 or 3) of ``x``."""
    bins = _bins(int(x.shape[axis]), size_out)
    lengths = {end - start for start, end in bins}
    if len(lengths) == 1:
        # Bins of one length L: a stride-1 average over L, then each bin's start. No
        # constant larger than the index list, where a pooling matrix would be megabytes.
        length = lengths.pop()
        kernel = (length, 1) if axis == 2 else (1, length)
        starts = [start for start, _ in bins]
        if starts == list(range(0, length * size_out, length)):
            return F.avg_pool2d(x, kernel, stride=kernel)
        pooled = F.avg_pool2d(x, kernel, stride=1)
        return torch.index_select(pooled, axis, torch.tensor(starts, dtype=torch.long))
    weights = torch.zeros(size_out, int(x.shape[axis]), dtype=x.dtype)
    for i, (start, end) in enumerate(bins):
        weights[i, start:end] = 1.0 / (end - start)
    if axis == 2:
        return torch.matmul(weights, x)
    return torch.matmul(x, weights.t())


def adaptive_avg_pool(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """``F.adaptive_avg_pool2d(x, size)``, in operators ONNX has for any pair of sizes."""
    return _pool_axis(_pool_axis(x, 2, size[0]), 3, size[1])


def _resize(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    return F.interpolate(x, size=size, mode="bilinear", align_corners=True)


class CBR(nn.Module):
    """Convolution, batch norm, PReLU (EdgeNets' ``espnet_utils.CBR``)."""

    def __init__(self, n_in: int, n_out: int, k: int, stride: int = 1, groups: int = 1) -> None:
        super().__init__()
        self.conv = nn.Conv2d(n_in, n_out, k, stride, (k - 1) // 2, bias=False, groups=groups)
        self.bn = nn.BatchNorm2d(n_out)
        self.act = nn.PReLU(n_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.act(self.bn(self.conv(x)))
        return result


class CB(nn.Module):
    """Convolution and batch norm."""

    def __init__(self, n_in: int, n_out: int, k: int, groups: int = 1) -> None:
        super().__init__()
        self.conv = nn.Conv2d(n_in, n_out, k, 1, (k - 1) // 2, bias=False, groups=groups)
        self.bn = nn.BatchNorm2d(n_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.bn(self.conv(x))
        return result


class BR(nn.Module):
    """Batch norm and PReLU."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.bn = nn.BatchNorm2d(n)
        self.act = nn.PReLU(n)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.act(self.bn(x))
        return result


class DilatedDW(nn.Module):
    """A depth-wise 3x3 with dilation ``d`` (EdgeNets' ``CDilated``)."""

    def __init__(self, n: int, stride: int, d: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(n, n, 3, stride, d, dilation=d, groups=n, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.conv(x)
        return result


class EESP(nn.Module):
    """Reduce, split into dilated depth-wise branches, fuse hierarchically, expand."""

    def __init__(self, n_in: int, n_out: int, stride: int, r_lim: int, residual: bool) -> None:
        super().__init__()
        n = n_out // BRANCHES
        self.proj_1x1 = CBR(n_in, n, 1, groups=BRANCHES)
        kernels = sorted(k if k <= r_lim else 3 for k in range(3, 3 + 2 * BRANCHES, 2))
        self.spp_dw = nn.ModuleList(DilatedDW(n, stride, (k - 1) // 2) for k in kernels)
        self.conv_1x1_exp = CB(n_out, n_out, 1, groups=BRANCHES)
        self.br_after_cat = BR(n_out)
        self.module_act = nn.PReLU(n_out)
        self.residual = residual  # False: a down-sampler's branch, returned before the PReLU

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        reduced = self.proj_1x1(x)
        branches = [self.spp_dw[0](reduced)]
        for conv in list(self.spp_dw)[1:]:
            branches.append(conv(reduced) + branches[-1])
        expanded: torch.Tensor = self.conv_1x1_exp(self.br_after_cat(torch.cat(branches, 1)))
        if not self.residual:
            return expanded
        if expanded.shape == x.shape:
            expanded = expanded + x
        result: torch.Tensor = self.module_act(expanded)
        return result


class DownSampler(nn.Module):
    """Average pool beside a strided EESP, plus the image pooled to the same size."""

    def __init__(self, n_in: int, n_out: int, r_lim: int) -> None:
        super().__init__()
        self.eesp = EESP(n_in, n_out - n_in, 2, r_lim, residual=False)
        self.avg = nn.AvgPool2d(3, 2, 1)
        self.inp_reinf = nn.Sequential(CBR(3, REINFORCEMENT, 3), CB(REINFORCEMENT, n_out, 1))
        self.act = nn.PReLU(n_out)

    def forward(self, x: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
        pooled = self.avg(x)
        out = torch.cat([pooled, self.eesp(x)], 1)
        while image.shape[2] != pooled.shape[2]:
            image = F.avg_pool2d(image, 3, 2, 1)
        result: torch.Tensor = self.act(out + self.inp_reinf(image))
        return result


class Encoder(nn.Module):
    """EdgeNets' ``EESPNet`` without its level 5 and classifier."""

    def __init__(self) -> None:
        super().__init__()
        c1, c2, c3, c4 = CHANNELS
        self.level1 = CBR(3, c1, 3, 2)
        self.level2_0 = DownSampler(c1, c2, RECEPTIVE_LIMITS[0])
        self.level3_0 = DownSampler(c2, c3, RECEPTIVE_LIMITS[1])
        lim3, lim4 = RECEPTIVE_LIMITS[2], RECEPTIVE_LIMITS[3]
        self.level3 = nn.ModuleList(EESP(c3, c3, 1, lim3, True) for _ in range(REPEATS[0]))
        self.level4_0 = DownSampler(c3, c4, lim3)
        self.level4 = nn.ModuleList(EESP(c4, c4, 1, lim4, True) for _ in range(REPEATS[1]))

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        l1 = self.level1(image)
        l2 = self.level2_0(l1, image)
        l3 = self.level3_0(l2, image)
        for block in self.level3:
            l3 = block(l3)
        l4 = self.level4_0(l3, image)
        for block in self.level4:
            l4 = block(l4)
        return [l1, l2, l3, l4]


def _cbr_seq(n_in: int, n_out: int, k: int, groups: int = 1) -> nn.Sequential:
    """EdgeNets' ``cnn_utils.CBR`` layout: ``cbr.0`` conv, ``cbr.1`` norm, ``cbr.2`` PReLU."""
    conv = nn.Conv2d(n_in, n_out, k, 1, (k - 1) // 2, bias=False, groups=groups)
    return nn.Sequential(conv, nn.BatchNorm2d(n_out), nn.PReLU(n_out))


class SeqCBR(nn.Module):
    def __init__(self, n_in: int, n_out: int, k: int, groups: int = 1) -> None:
        super().__init__()
        self.cbr = _cbr_seq(n_in, n_out, k, groups)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.cbr(x)
        return result


class SeqBR(nn.Module):
    def __init__(self, n: int) -> None:
        super().__init__()
        self.br = nn.Sequential(nn.BatchNorm2d(n), nn.PReLU(n))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.br(x)
        return result


class Shuffle(nn.Module):
    """Channel shuffle over ``groups`` groups."""

    def __init__(self, groups: int) -> None:
        super().__init__()
        self.groups = groups

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        x = x.reshape(b, self.groups, c // self.groups, h, w).transpose(1, 2)
        return x.reshape(b, c, h, w)


class EfficientPyrPool(nn.Module):
    """A depth-wise 3x3 of the projected map at five scales, shuffled and merged."""

    def __init__(self, n_in: int, proj: int, n_out: int, last_br: bool = True) -> None:
        super().__init__()
        self.projection_layer = SeqCBR(n_in, proj, 1)
        self.stages = nn.ModuleList(
            nn.Conv2d(proj, proj, 3, 1, 1, bias=False, groups=proj) for _ in PYRAMID_SCALES
        )
        n = len(PYRAMID_SCALES)
        self.merge_layer = nn.Sequential(
            SeqBR(proj * n),
            Shuffle(n),
            SeqCBR(proj * n, proj, 3, groups=proj),
            nn.Conv2d(proj, n_out, 1, bias=not last_br),
        )
        self.br = SeqBR(n_out) if last_br else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.projection_layer(x)
        h, w = int(x.shape[2]), int(x.shape[3])
        levels = []
        for scale, stage in zip(PYRAMID_SCALES, self.stages, strict=True):
            size = (max(5, math.ceil(h * scale)), max(5, math.ceil(w * scale)))
            if scale < 1.0:
                levels.append(_resize(stage(adaptive_avg_pool(x, size)), (h, w)))
            elif scale > 1.0:
                levels.append(adaptive_avg_pool(stage(_resize(x, size)), (h, w)))
            else:
                levels.append(stage(x))
        out = self.merge_layer(torch.cat(levels, 1))
        result: torch.Tensor = out if self.br is None else self.br(out)
        return result


class EfficientPWConv(nn.Module):
    """A grouped 3x3 from ``n_in`` to ``n_out`` channels, gated by a pooled sigmoid."""

    def __init__(self, n_in: int, n_out: int) -> None:
        super().__init__()
        self.wt_layer = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Conv2d(n_in, n_out, 1, bias=False), nn.Sigmoid()
        )
        self.expansion_layer = SeqCBR(n_in, n_out, 3, groups=math.gcd(n_in, n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.expansion_layer(x) * self.wt_layer(x)
        return result


class ESPNetv2Seg(nn.Module):
    """ESPNetv2 segmentation, s = 2.0, Cityscapes decoder widths (64, 48, 32, classes)."""

    def __init__(self, num_classes: int = NUM_CLASSES) -> None:
        super().__init__()
        self.base_net = Encoder()
        c1, c2, c3, c4 = CHANNELS
        dec = (64, 48, 32, num_classes)
        proj = min(num_classes // 2, 16)
        self.bu_dec_l1 = EfficientPyrPool(c4, proj, dec[0])
        self.bu_dec_l2 = EfficientPyrPool(dec[0], proj, dec[1])
        self.bu_dec_l3 = EfficientPyrPool(dec[1], proj, dec[2])
        self.bu_dec_l4 = EfficientPyrPool(dec[2], proj, dec[3], last_br=False)
        self.merge_enc_dec_l2 = EfficientPWConv(c3, dec[0])
        self.merge_enc_dec_l3 = EfficientPWConv(c2, dec[1])
        self.merge_enc_dec_l4 = EfficientPWConv(c1, dec[2])
        self.bu_br_l2 = nn.Sequential(nn.BatchNorm2d(dec[0]), nn.PReLU(dec[0]))
        self.bu_br_l3 = nn.Sequential(nn.BatchNorm2d(dec[1]), nn.PReLU(dec[1]))
        self.bu_br_l4 = nn.Sequential(nn.BatchNorm2d(dec[2]), nn.PReLU(dec[2]))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """``(1, 3, H, W)`` normalized RGB -> ``(1, classes, H / 2, W / 2)`` logits."""
        l1, l2, l3, l4 = self.base_net(image)
        out = self.bu_dec_l1(l4)
        steps = (
            (l3, self.merge_enc_dec_l2, self.bu_br_l2, self.bu_dec_l2),
            (l2, self.merge_enc_dec_l3, self.bu_br_l3, self.bu_dec_l3),
            (l1, self.merge_enc_dec_l4, self.bu_br_l4, self.bu_dec_l4),
        )
        for skip, merge, norm, decode in steps:
            up = _resize(out, (2 * int(out.shape[2]), 2 * int(out.shape[3])))
            out = decode(norm(merge(skip) + up))
        result: torch.Tensor = out
        return result


class ExportPReLU(nn.Module):
    """PReLU as ``relu(x) + a min(x, 0)``: the same values, and onnxruntime runs these
    element-wise operators over an ``(N, C, H, W)`` map about ten times faster than its
    broadcasting ``PRelu`` (measured: 0.8 against 10.5 ms on 128 x 72 x 128, 1 thread)."""

    def __init__(self, prelu: nn.PReLU) -> None:
        super().__init__()
        self.slope: torch.Tensor
        self.register_buffer("slope", prelu.weight.detach().reshape(1, -1, 1, 1).clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x) + self.slope * torch.clamp(x, max=0.0)


def for_export(net: nn.Module) -> nn.Module:
    """A copy of ``net`` with every :class:`~torch.nn.PReLU` replaced by
    :class:`ExportPReLU`."""
    clone = copy.deepcopy(net).eval()
    for module in list(clone.modules()):
        for child_name, child in list(module.named_children()):
            if isinstance(child, nn.PReLU):
                setattr(module, child_name, ExportPReLU(child))
    return clone
