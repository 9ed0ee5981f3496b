"""The YOLOX loss with SimOTA assignment, and ignore regions.

Per image: candidate cells of a ground-truth box are those whose centre lies in the box or
within ``center_radius`` strides of its centre, on the levels the box is big enough for
(stride 8 always; 16 from a longer side of 16 px, 32 from 32 px, so a 12 x 19 px person
gets its positives at stride 8). SimOTA costs ``cls + 3 * -log(IoU)`` (+1e5 outside
box-and-centre), each box takes its ``k`` cheapest candidates with ``k`` the sum of its
top-10 IoUs (at least ``min_k``), and a cell claimed twice goes to the cheaper box.

Loss, over the batch, divided by the number of positives: ``5 * GIoU loss`` on positives,
objectness BCE on every cell except the negatives whose centre lies in an ignore box
(DontCare, and boxes the crop cut to under half), class BCE on positives against
``one_hot * IoU``, and an optional L1 on the raw offsets (YOLOX adds it late).

Example::

    loss, parts = yolox_loss(raw, grid, strides, targets, l1=False)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F  # noqa: N812

CENTER_RADIUS = 2.5
TOP_Q = 10
MIN_K = 2
MIN_SIDE_FOR_STRIDE = {8: 0.0, 16: 16.0, 32: 32.0}


@dataclass(frozen=True, slots=True)
class Targets:
    """One image's ground truth: ``boxes (G, 4)`` x0, y0, x1, y1 px, ``classes (G,)``
    int64, ``ignore (D, 4)`` x0, y0, x1, y1 px regions with no negative loss."""

    boxes: torch.Tensor
    classes: torch.Tensor
    ignore: torch.Tensor


def decode(raw: torch.Tensor, grid: torch.Tensor, strides: torch.Tensor) -> torch.Tensor:
    """Raw ``(..., N, 4)`` offsets to ``(..., N, 4)`` x0, y0, x1, y1 px."""
    s = strides[:, None]
    xy = (raw[..., :2] + grid) * s
    wh = torch.exp(raw[..., 2:4].clamp(max=10.0)) * s
    return torch.cat((xy - wh / 2, xy + wh / 2), dim=-1)


def pair_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``(len(a), len(b))`` IoU of x0, y0, x1, y1 boxes."""
    lt = torch.maximum(a[:, None, :2], b[None, :, :2])
    rb = torch.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = (rb - lt).clamp(min=0).prod(2)
    area_a = (a[:, 2:] - a[:, :2]).clamp(min=0).prod(1)
    area_b = (b[:, 2:] - b[:, :2]).clamp(min=0).prod(1)
    return inter / (area_a[:, None] + area_b[None] - inter + 1e-9)


def giou_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``1 - GIoU`` per row of matched x0, y0, x1, y1 boxes."""
    lt = torch.maximum(pred[:, :2], target[:, :2])
    rb = torch.minimum(pred[:, 2:], target[:, 2:])
    inter = (rb - lt).clamp(min=0).prod(1)
    area_p = (pred[:, 2:] - pred[:, :2]).clamp(min=0).prod(1)
    area_t = (target[:, 2:] - target[:, :2]).clamp(min=0).prod(1)
    union = area_p + area_t - inter + 1e-9
    enclose = torch.maximum(pred[:, 2:], target[:, 2:]) - torch.minimum(pred[:, :2], target[:, :2])
    enclose_area = enclose.clamp(min=0).prod(1) + 1e-9
    giou = inter / union - (enclose_area - union) / enclose_area
    return 1.0 - giou


def in_boxes(centres: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """``(len(boxes), len(centres))``: the point lies inside the box."""
    x, y = centres[None, :, 0], centres[None, :, 1]
    return (
        (x > boxes[:, None, 0])
        & (x < boxes[:, None, 2])
        & (y > boxes[:, None, 1])
        & (y < boxes[:, None, 3])
    )


def simota(
    pred_boxes: torch.Tensor,
    obj_logit: torch.Tensor,
    cls_logit: torch.Tensor,
    *,
    centres: torch.Tensor,
    strides: torch.Tensor,
    t: Targets,
    min_k: int = MIN_K,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Assign cells to boxes (no gradient). Returns the positive mask ``(N,)``, the matched
    box index per positive ``(P,)`` and the IoU of each positive with its box ``(P,)``."""
    n, g = centres.shape[0], t.boxes.shape[0]
    wh = t.boxes[:, 2:] - t.boxes[:, :2]
    centre = (t.boxes[:, :2] + t.boxes[:, 2:]) / 2
    inside = in_boxes(centres, t.boxes)
    near = ((centres[None] - centre[:, None]).abs() < CENTER_RADIUS * strides[None, :, None]).all(2)
    side = wh.max(1).values
    allowed = torch.zeros(g, n, dtype=torch.bool)
    for s, need in MIN_SIDE_FOR_STRIDE.items():
        allowed |= (strides[None] == s) & (side[:, None] >= need)
    cand = (inside | near) & allowed
    fg = cand.any(0)
    both = (inside & near & allowed)[:, fg]
    cand_f = cand[:, fg]
    ious = pair_iou(t.boxes, pred_boxes[fg])
    k_cls = cls_logit.shape[1]
    onehot = F.one_hot(t.classes, k_cls).float()
    p = (torch.sigmoid(cls_logit[fg]) * torch.sigmoid(obj_logit[fg, None])).sqrt()
    cls_cost = F.binary_cross_entropy(
        p[None].expand(g, -1, -1), onehot[:, None].expand(-1, p.shape[0], -1), reduction="none"
    ).sum(2)
    cost = cls_cost + 3.0 * -torch.log(ious + 1e-8) + 1e5 * (~both).float() + 1e8 * (~cand_f)
    m = ious.shape[1]
    topk = torch.topk(ious * cand_f, min(TOP_Q, m), dim=1).values
    ks = topk.sum(1).int().clamp(min=min_k)
    ks = torch.minimum(ks, cand_f.sum(1).int().clamp(min=1))
    matching = torch.zeros(g, m, dtype=torch.bool)
    for j in range(g):
        idx = torch.topk(cost[j], int(ks[j]), largest=False).indices
        matching[j, idx] = True
    multi = matching.sum(0) > 1
    if multi.any():
        best = cost[:, multi].argmin(0)
        matching[:, multi] = False
        matching[best, multi.nonzero()[:, 0]] = True
    chosen = matching.any(0)
    matched = matching[:, chosen].float().argmax(0)
    pos = torch.zeros(n, dtype=torch.bool)
    fg_idx = fg.nonzero()[:, 0]
    pos[fg_idx[chosen]] = True
    pos_iou = ious[:, chosen].gather(0, matched[None])[0]
    return pos, matched, pos_iou


def _l1_term(
    raw_box: torch.Tensor, gt: torch.Tensor, grid: torch.Tensor, strides: torch.Tensor
) -> torch.Tensor:
    """L1 between the positives' raw box outputs and their matched boxes in raw form."""
    s = strides[:, None]
    cxcy = (gt[:, :2] + gt[:, 2:]) / 2 / s - grid
    lwh = torch.log(((gt[:, 2:] - gt[:, :2]) / s).clamp(min=1e-4))
    return (raw_box - torch.cat((cxcy, lwh), 1)).abs().sum(1)


def yolox_loss(
    raw: torch.Tensor,
    grid: torch.Tensor,
    strides: torch.Tensor,
    targets: list[Targets],
    *,
    l1: bool = False,
    min_k: int = MIN_K,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The batch loss of raw ``(B, N, 5 + K)`` network rows; also its parts and positives."""
    boxes = decode(raw[..., :4], grid, strides)
    centres = (grid + 0.5) * strides[:, None]
    obj_t = torch.zeros(raw.shape[:2])
    obj_w = torch.ones(raw.shape[:2])
    box_terms, cls_terms, l1_terms = [], [], []
    num_fg = 0
    for b, t in enumerate(targets):
        if len(t.ignore):
            obj_w[b] = (~in_boxes(centres, t.ignore).any(0)).float()
        if not len(t.boxes):
            continue
        with torch.no_grad():
            pos, matched, pos_iou = simota(
                boxes[b].detach(),
                raw[b, :, 4].detach(),
                raw[b, :, 5:].detach(),
                centres=centres,
                strides=strides,
                t=t,
                min_k=min_k,
            )
        obj_t[b, pos] = 1.0
        obj_w[b, pos] = 1.0
        num_fg += int(pos.sum())
        gt = t.boxes[matched]
        box_terms.append(giou_loss(boxes[b, pos], gt))
        cls_t = F.one_hot(t.classes[matched], raw.shape[2] - 5).float() * pos_iou[:, None]
        cls_terms.append(
            F.binary_cross_entropy_with_logits(raw[b, pos, 5:], cls_t, reduction="none").sum(1)
        )
        if l1:
            l1_terms.append(_l1_term(raw[b, pos, :4], gt, grid[pos], strides[pos]))
    norm = max(num_fg, 1)
    loss_obj = (
        F.binary_cross_entropy_with_logits(raw[..., 4], obj_t, reduction="none") * obj_w
    ).sum() / norm
    zero = raw.sum() * 0.0
    loss_box = 5.0 * torch.cat(box_terms).sum() / norm if box_terms else zero
    loss_cls = torch.cat(cls_terms).sum() / norm if cls_terms else zero
    loss_l1 = torch.cat(l1_terms).sum() / norm if l1_terms else zero
    loss = loss_box + loss_obj + loss_cls + loss_l1
    parts = {
        "box": loss_box.item(),
        "obj": loss_obj.item(),
        "cls": loss_cls.item(),
        "l1": loss_l1.item(),
        "fg_per_image": num_fg / max(len(targets), 1),
    }
    return loss, parts
