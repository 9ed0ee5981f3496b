"""The LiDAR network (SalsaNext-lite) and its warm start from an exported ONNX graph.

:class:`LidarNet` is the architecture of the bundled LiDAR model; the training scripts
(``scripts/training/nets.py``) import it and its building blocks from here, so the network
``semfuse adapt`` fine-tunes is the one the bundled model was trained as.

**Warm start** (:func:`load_onnx_weights`). The exported graph has each BatchNorm folded into
the convolution before it (``W' = W * gamma / sqrt(var + eps)``, ``b' = beta - mean * gamma /
sqrt(var + eps)``). The graph's ``Conv`` nodes are matched to the torch convolutions in
execution order (forward hooks record it), every weight shape and the group, stride and
dilation checked; the folded weight goes into the convolution and the BatchNorm after it
becomes the identity plus the folded bias (mean 0, var ``1 - eps``, gamma 1, beta ``b'``).
Such a net must keep its BatchNorm layers in eval mode while it is fine-tuned
(:func:`freeze_batchnorm`): batch statistics would undo the folding. Gamma and beta stay
trainable, a per-channel scale and shift.

Example::

    net = LidarNet(num_classes=15)
    load_onnx_weights(net, Path("model.onnx"), (1, 5, 64, 512))
    logits = net(torch.zeros(1, 5, 64, 512))  # (1, 15, 64, 512)
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from semfuse_cli._arrays import F32
from semfuse_cli.adaptation.errors import AdaptationError


def cbr(
    cin: int, cout: int, k: int = 3, s: int = 1, *, d: int = 1, groups: int = 1
) -> nn.Sequential:
    """Conv + BatchNorm + ReLU."""
    pad = d * (k // 2)
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, s, pad, dilation=d, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class DSConv(nn.Module):
    """Depthwise-separable conv (MobileNet): dw 3x3 + BN + ReLU, pw 1x1 + BN (+ ReLU);
    residual when shapes allow."""

    def __init__(self, cin: int, cout: int, s: int = 1, d: int = 1) -> None:
        super().__init__()
        self.dw = cbr(cin, cin, 3, s, d=d, groups=cin)
        self.pw = nn.Sequential(nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.res = s == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.pw(self.dw(x))
        return F.relu(y + x if self.res else y)


def upsample_to(x: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """``x`` resized bilinearly to the spatial size of ``ref``."""
    return F.interpolate(x, size=ref.shape[-2:], mode="bilinear", align_corners=False)


class LidarNet(nn.Module):
    """SalsaNext-lite on ``(B, 5, h, w)`` range images (``h``, ``w`` multiples of 4);
    logits ``(B, num_classes, h, w)`` at full resolution."""

    def __init__(self, num_classes: int, in_ch: int = 5) -> None:
        super().__init__()
        self.stem = cbr(in_ch, 16, 3)  # 64 x 512
        self.down1 = nn.Sequential(DSConv(16, 32, 2), DSConv(32, 32, d=2))  # 32 x 256
        self.down2 = nn.Sequential(
            DSConv(32, 64, 2), DSConv(64, 64, d=2), DSConv(64, 64, d=4), DSConv(64, 64, d=8)
        )  # 16 x 128
        self.up1 = nn.Sequential(cbr(64 + 32, 48, 1), DSConv(48, 48))
        self.reduce = cbr(48, 24, 1)
        self.skip0 = cbr(16, 24, 1)
        self.head = nn.Conv2d(24, num_classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f0 = self.stem(x)
        f1 = self.down1(f0)
        f2 = self.down2(f1)
        y = self.up1(torch.cat([upsample_to(f2, f1), f1], 1))
        y = F.relu(upsample_to(self.reduce(y), f0) + self.skip0(f0))
        out: torch.Tensor = self.head(y)
        return out


def conv_order(net: nn.Module, input_shape: Sequence[int]) -> list[nn.Conv2d]:
    """The net's convolutions in the order one forward pass runs them."""
    order: list[nn.Conv2d] = []
    hooks = [
        m.register_forward_hook(lambda mod, _i, _o: order.append(mod))
        for m in net.modules()
        if isinstance(m, nn.Conv2d)
    ]
    was_training = net.training
    try:
        net.eval()
        with torch.no_grad():
            net(torch.zeros(tuple(input_shape)))
    finally:
        for h in hooks:
            h.remove()
        net.train(was_training)
    return order


def _batchnorm_after(net: nn.Module) -> dict[nn.Conv2d, nn.BatchNorm2d]:
    """Each convolution followed by a BatchNorm in the same ``nn.Sequential``."""
    pairs: dict[nn.Conv2d, nn.BatchNorm2d] = {}
    for module in net.modules():
        if isinstance(module, nn.Sequential):
            items = list(module)
            for a, b in itertools.pairwise(items):
                if isinstance(a, nn.Conv2d) and isinstance(b, nn.BatchNorm2d):
                    pairs[a] = b
    return pairs


def _graph_convs(
    onnx_path: Path,
) -> list[tuple[str, F32, F32 | None, dict[str, Any]]]:
    """``(name, weight, bias, attributes)`` of every Conv node of the graph, in node order
    (an exported graph lists its nodes in execution order)."""
    import onnx
    from onnx import numpy_helper

    try:
        model = onnx.load(str(onnx_path))
    except Exception as err:  # onnx raises its own DecodeError, OSError, ...
        raise AdaptationError(
            f"cannot read the base model {onnx_path}: {err}; pass --base a LiDAR manifest "
            "whose model is an ONNX file."
        ) from err
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    convs = []
    for node in model.graph.node:
        if node.op_type != "Conv":
            continue
        if len(node.input) < 2 or node.input[1] not in inits:
            raise AdaptationError(
                f"{onnx_path}: Conv node {node.name!r} has no constant weight, so its weights "
                "cannot be loaded into the LiDAR network."
            )
        weight = inits[node.input[1]].astype(np.float32)
        bias = inits.get(node.input[2]) if len(node.input) > 2 else None
        attrs = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
        convs.append((node.name, weight, None if bias is None else bias.astype(np.float32), attrs))
    return convs


def _check_conv(conv: nn.Conv2d, name: str, weight: F32, attrs: dict[str, Any], where: str) -> None:
    want = tuple(conv.weight.shape)
    checks = (
        ("weight shape", tuple(weight.shape), want),
        ("group", int(attrs.get("group", 1)), conv.groups),
        ("strides", tuple(attrs.get("strides", (1, 1))), tuple(conv.stride)),
        ("dilations", tuple(attrs.get("dilations", (1, 1))), tuple(conv.dilation)),
    )
    for what, got, expected in checks:
        if got != expected:
            raise AdaptationError(
                f"{where}: Conv node {name!r} has {what} {got}, the LiDAR network's layer "
                f"expects {expected}; --base must be a model of semfuse's LiDAR architecture "
                "(the bundled one or an earlier semfuse adapt output)."
            )


def load_onnx_weights(net: nn.Module, onnx_path: Path, input_shape: Sequence[int]) -> int:
    """Load the (BatchNorm-folded) weights of an exported graph into ``net`` (module doc).

    Returns:
        The number of convolutions loaded.

    Raises:
        AdaptationError: the graph's convolutions do not match the net's, in number, order,
            shape or attributes.
    """
    convs = conv_order(net, input_shape)
    graph = _graph_convs(onnx_path)
    if len(graph) != len(convs):
        raise AdaptationError(
            f"{onnx_path} has {len(graph)} Conv nodes, the LiDAR network {len(convs)}; --base "
            "must be a model of semfuse's LiDAR architecture (the bundled one or an earlier "
            "semfuse adapt output)."
        )
    bns = _batchnorm_after(net)
    with torch.no_grad():
        for conv, (name, weight, bias, attrs) in zip(convs, graph, strict=True):
            _check_conv(conv, name, weight, attrs, str(onnx_path))
            folded = np.zeros(weight.shape[0], np.float32) if bias is None else bias
            if folded.shape != (weight.shape[0],):
                raise AdaptationError(
                    f"{onnx_path}: Conv node {name!r} has a bias of shape {folded.shape}."
                )
            conv.weight.copy_(torch.from_numpy(weight))
            bn = bns.get(conv)
            if bn is None:
                if conv.bias is None:
                    raise AdaptationError(
                        f"{onnx_path}: Conv node {name!r} has a bias the network's layer lacks."
                    )
                conv.bias.copy_(torch.from_numpy(folded))
                continue
            mean, var = bn.running_mean, bn.running_var
            assert mean is not None and var is not None  # track_running_stats (the default)
            mean.zero_()
            var.fill_(1.0 - bn.eps)
            bn.weight.fill_(1.0)
            bn.bias.copy_(torch.from_numpy(folded))
    return len(convs)


def freeze_batchnorm(net: nn.Module) -> None:
    """Put every BatchNorm in eval mode (running statistics, no updates); call after
    ``net.train()``."""
    for module in net.modules():
        if isinstance(module, nn.modules.batchnorm._BatchNorm):
            module.eval()
