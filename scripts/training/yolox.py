"""YOLOX-nano in torch (depth 0.33, width 0.25, depthwise, strides 8/16/32, decoupled head),
warm-started from the COCO ``yolox_nano.onnx`` export.

That export has its BatchNorms folded into the convolutions (no ``BatchNormalization``
node; every conv carries a bias), so this network is written conv-with-bias, SiLU, no BN:
the folded weights load unchanged and fine-tuning keeps COCO's normalization frozen (as
detectors fine-tuned with frozen BN do). The layers follow Megvii's YOLOX code
(``CSPDarknet``, ``YOLOPAFPN``, ``YOLOXHead``) in its execution order, which is the order of
the ONNX graph's ``Conv`` nodes; :func:`load_onnx_weights` maps them one to one, checks
every shape, and :func:`check_against_onnx` compares the ported COCO net with onnxruntime.

Example::

    net = YoloxNano(num_classes=80, in_channels=3)
    load_onnx_weights(net, Path("yolox_nano.onnx"))
    net = to_thermal(net, keep_classes=(0, 2, 1))  # 1 grey channel; person, car, bicycle
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from semfuse_cli._arrays import F32

STRIDES = (8, 16, 32)
WIDTH = 0.25
DEPTH = 0.33
COCO_PERSON_CAR_BICYCLE = (0, 2, 1)  # COCO rows of person, car, bicycle, in our class order


class ConvAct(nn.Module):
    """Conv with bias (BN folded) and SiLU."""

    def __init__(self, cin: int, cout: int, k: int, stride: int = 1, groups: int = 1) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, k, stride, (k - 1) // 2, groups=groups, bias=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.silu(self.conv(x))


def dw_conv(cin: int, cout: int, k: int, stride: int) -> nn.Sequential:
    """YOLOX ``DWConv``: depthwise k x k then pointwise 1 x 1, both activated."""
    return nn.Sequential(ConvAct(cin, cin, k, stride, groups=cin), ConvAct(cin, cout, 1))


class Bottleneck(nn.Module):
    def __init__(self, c: int, shortcut: bool) -> None:
        super().__init__()
        self.conv1 = ConvAct(c, c, 1)
        self.conv2 = dw_conv(c, c, 3, 1)
        self.shortcut = shortcut

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y: torch.Tensor = self.conv2(self.conv1(x))
        return x + y if self.shortcut else y


class CSPLayer(nn.Module):
    def __init__(self, cin: int, cout: int, n: int, shortcut: bool = True) -> None:
        super().__init__()
        hidden = cout // 2
        self.conv1 = ConvAct(cin, hidden, 1)
        self.conv2 = ConvAct(cin, hidden, 1)
        self.conv3 = ConvAct(2 * hidden, cout, 1)
        self.m = nn.Sequential(*[Bottleneck(hidden, shortcut) for _ in range(n)])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1 = self.conv1(x)
        x2 = self.conv2(x)
        out: torch.Tensor = self.conv3(torch.cat((self.m(x1), x2), dim=1))
        return out


class SPPBottleneck(nn.Module):
    def __init__(self, cin: int, cout: int, kernels: tuple[int, ...] = (5, 9, 13)) -> None:
        super().__init__()
        hidden = cin // 2
        self.conv1 = ConvAct(cin, hidden, 1)
        self.pools = nn.ModuleList([nn.MaxPool2d(k, 1, k // 2) for k in kernels])
        self.conv2 = ConvAct(hidden * (len(kernels) + 1), cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.conv1(x)
        out: torch.Tensor = self.conv2(torch.cat([x] + [p(x) for p in self.pools], dim=1))
        return out


class Focus(nn.Module):
    """Space-to-depth (2 x 2 patches stacked as channels) then a 3 x 3 conv."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.conv = ConvAct(cin * 4, cout, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        tl, tr = x[..., ::2, ::2], x[..., ::2, 1::2]
        bl, br = x[..., 1::2, ::2], x[..., 1::2, 1::2]
        out: torch.Tensor = self.conv(torch.cat((tl, bl, tr, br), dim=1))
        return out


class Head(nn.Module):
    """Decoupled head of one level: stem, 2 class convs, 2 box convs, three 1 x 1 preds."""

    def __init__(self, cin: int, hidden: int, num_classes: int) -> None:
        super().__init__()
        self.stem = ConvAct(cin, hidden, 1)
        self.cls_convs = nn.Sequential(dw_conv(hidden, hidden, 3, 1), dw_conv(hidden, hidden, 3, 1))
        self.cls_pred = nn.Conv2d(hidden, num_classes, 1)
        self.reg_convs = nn.Sequential(dw_conv(hidden, hidden, 3, 1), dw_conv(hidden, hidden, 3, 1))
        self.reg_pred = nn.Conv2d(hidden, 4, 1)
        self.obj_pred = nn.Conv2d(hidden, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, 4 + 1 + K, H, W)`` raw box offsets, objectness logit, class logits."""
        x = self.stem(x)
        cls = self.cls_pred(self.cls_convs(x))
        reg_feat = self.reg_convs(x)
        return torch.cat((self.reg_pred(reg_feat), self.obj_pred(reg_feat), cls), dim=1)


class YoloxNano(nn.Module):
    """YOLOX-nano; ``forward`` returns raw ``(B, N, 5 + K)`` rows over strides 8, 16, 32
    (row-major cells per level): box offsets, objectness logit, class logits."""

    def __init__(self, num_classes: int, in_channels: int) -> None:
        super().__init__()
        c = int(64 * WIDTH)  # 16
        d = max(round(3 * DEPTH), 1)  # 1
        self.num_classes = num_classes
        self.stem = Focus(in_channels, c)
        self.dark2 = nn.Sequential(dw_conv(c, 2 * c, 3, 2), CSPLayer(2 * c, 2 * c, d))
        self.dark3 = nn.Sequential(dw_conv(2 * c, 4 * c, 3, 2), CSPLayer(4 * c, 4 * c, 3 * d))
        self.dark4 = nn.Sequential(dw_conv(4 * c, 8 * c, 3, 2), CSPLayer(8 * c, 8 * c, 3 * d))
        self.dark5 = nn.Sequential(
            dw_conv(8 * c, 16 * c, 3, 2),
            SPPBottleneck(16 * c, 16 * c),
            CSPLayer(16 * c, 16 * c, d, shortcut=False),
        )
        c3, c4, c5 = 4 * c, 8 * c, 16 * c  # 64, 128, 256
        self.lateral_conv0 = ConvAct(c5, c4, 1)
        self.c3_p4 = CSPLayer(2 * c4, c4, d, shortcut=False)
        self.reduce_conv1 = ConvAct(c4, c3, 1)
        self.c3_p3 = CSPLayer(2 * c3, c3, d, shortcut=False)
        self.bu_conv2 = dw_conv(c3, c3, 3, 2)
        self.c3_n3 = CSPLayer(2 * c3, c4, d, shortcut=False)
        self.bu_conv1 = dw_conv(c4, c4, 3, 2)
        self.c3_n4 = CSPLayer(2 * c4, c5, d, shortcut=False)
        hidden = int(256 * WIDTH)
        self.heads = nn.ModuleList([Head(ch, hidden, num_classes) for ch in (c3, c4, c5)])

    def levels(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Per-level ``(B, 5 + K, H / s, W / s)`` raw maps."""
        x3 = self.dark3(self.dark2(self.stem(x)))
        x4 = self.dark4(x3)
        x5 = self.dark5(x4)
        fpn0 = self.lateral_conv0(x5)
        f0 = self.c3_p4(torch.cat((F.interpolate(fpn0, scale_factor=2.0), x4), dim=1))
        fpn1 = self.reduce_conv1(f0)
        pan2 = self.c3_p3(torch.cat((F.interpolate(fpn1, scale_factor=2.0), x3), dim=1))
        pan1 = self.c3_n3(torch.cat((self.bu_conv2(pan2), fpn1), dim=1))
        pan0 = self.c3_n4(torch.cat((self.bu_conv1(pan1), fpn0), dim=1))
        return [h(f) for h, f in zip(self.heads, (pan2, pan1, pan0), strict=True)]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        outs = self.levels(x)
        return torch.cat([o.flatten(2) for o in outs], dim=2).permute(0, 2, 1)


class RawExport(nn.Module):
    """The YOLOX export layout: ``(1, N, 5 + K)`` rows raw ``x, y, w, h`` (not grid-decoded),
    sigmoid objectness, sigmoid class scores."""

    def __init__(self, net: YoloxNano) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        raw = self.net(x)
        return torch.cat((raw[..., :4], torch.sigmoid(raw[..., 4:])), dim=2)


def grid_and_strides(height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Cell ``(N, 2)`` x, y indices and ``(N,)`` strides in the network's row order."""
    grids, strides = [], []
    for s in STRIDES:
        h, w = height // s, width // s
        yy, xx = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        grids.append(torch.stack((xx, yy), dim=2).reshape(-1, 2))
        strides.append(torch.full((h * w,), float(s)))
    return torch.cat(grids).float(), torch.cat(strides)


def _conv_order(net: nn.Module, in_channels: int) -> list[nn.Conv2d]:
    """The network's convs in execution order (a forward pass with hooks)."""
    order: list[nn.Conv2d] = []
    hooks = [
        m.register_forward_hook(lambda mod, _i, _o: order.append(mod))  # type: ignore[arg-type]
        for m in net.modules()
        if isinstance(m, nn.Conv2d)
    ]
    with torch.no_grad():
        net(torch.zeros(1, in_channels, 64, 64))
    for h in hooks:
        h.remove()
    return order


def onnx_conv_weights(path: Path) -> list[tuple[F32, F32]]:
    """Weight and bias of every ``Conv`` node of an ONNX graph, in graph order."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(path))
    init = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    out = []
    for node in model.graph.node:
        if node.op_type != "Conv":
            continue
        if len(node.input) != 3:
            raise RuntimeError(f"{path}: Conv {node.name} has no bias (BN not folded?)")
        out.append((init[node.input[1]].astype(np.float32), init[node.input[2]].astype(np.float32)))
    return out


def load_onnx_weights(net: YoloxNano, path: Path) -> int:
    """Copy every conv of the COCO export into ``net`` (3 input channels, 80 classes);
    every tensor must map by order and shape. Returns the number of convs loaded."""
    convs = _conv_order(net, 3)
    weights = onnx_conv_weights(path)
    if len(convs) != len(weights):
        raise RuntimeError(f"{path}: {len(weights)} convs, the torch net has {len(convs)}")
    with torch.no_grad():
        for i, (conv, (w, b)) in enumerate(zip(convs, weights, strict=True)):
            if tuple(conv.weight.shape) != w.shape or conv.bias is None:
                raise RuntimeError(f"conv {i}: onnx {w.shape}, torch {tuple(conv.weight.shape)}")
            conv.weight.copy_(torch.from_numpy(w))
            conv.bias.copy_(torch.from_numpy(b))
    return len(convs)


def to_thermal(net: YoloxNano, keep_classes: tuple[int, ...]) -> YoloxNano:
    """A 1-channel, ``len(keep_classes)``-class copy of a loaded 3-channel net: the stem's
    weights summed over the colour channels of each 2 x 2 patch (grey = 3 equal channels),
    the class preds' rows ``keep_classes`` of the COCO rows."""
    out = YoloxNano(len(keep_classes), 1)
    state = {k: v for k, v in net.state_dict().items() if ".cls_pred." not in k}
    w = state["stem.conv.conv.weight"]  # (16, 12, 3, 3): 4 patches x 3 colours
    state["stem.conv.conv.weight"] = w.reshape(w.shape[0], 4, 3, *w.shape[2:]).sum(2)
    for i, head in enumerate(net.heads):
        assert isinstance(head, Head)
        idx = torch.tensor(keep_classes)
        state[f"heads.{i}.cls_pred.weight"] = head.cls_pred.weight.detach()[idx].clone()
        bias = head.cls_pred.bias
        assert bias is not None
        state[f"heads.{i}.cls_pred.bias"] = bias.detach()[idx].clone()
    out.load_state_dict(state)
    return out


def check_against_onnx(net: YoloxNano, path: Path, size: int = 416) -> float:
    """Max abs difference of the ported COCO net (raw export layout) and onnxruntime on a
    random 0-255 image."""
    import onnxruntime as ort

    x = torch.rand(1, 3, size, size, generator=torch.Generator().manual_seed(0)) * 255
    with torch.no_grad():
        want = RawExport(net).eval()(x).numpy()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(None, {sess.get_inputs()[0].name: x.numpy()})[0]
    return float(np.max(np.abs(got - want)))


def warm_started(path: Path) -> YoloxNano:
    """The thermal net (1 channel; person, car, bicycle) from the COCO export's weights."""
    coco = YoloxNano(80, 3)
    load_onnx_weights(coco, path)
    return to_thermal(coco, COCO_PERSON_CAR_BICYCLE)
