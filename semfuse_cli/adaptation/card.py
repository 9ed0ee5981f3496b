"""The adapted model's report (``adapt.json``) and card (``MODEL_CARD.md``).

The report is plain JSON: the command, the runs, the pseudo-labels per class and kind with
their precision against the annotated maps, the training curve, the before/after scores on
the val run, the reliability prior and the machine. The card is the same as Markdown
tables; :func:`card_markdown` reads only the report, so the two cannot disagree.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from semfuse_cli.adaptation.dataset import KINDS, TrainingSet
from semfuse_cli.adaptation.evaluate import ValidationReport
from semfuse_cli.adaptation.train import TrainResult
from semfuse_cli.evaluation.config import PAPER_CLASSES
from semfuse_cli.taxonomy import Taxonomy

FORMAT = "semfuse-adapt/1"
_KIND_NAMES = {"agreed": "LiDAR agrees", "image_only": "image alone", "propagated": "propagated"}
_SOURCE_NAMES = {
    "base": "base model",
    "adapted": "adapted (network argmax)",
    "adapted+prior": "adapted, with its prior (as `process` labels)",
}


def _num(value: float) -> float | None:
    return None if not math.isfinite(value) else round(float(value), 6)


def _per_class(values: np.ndarray[Any, Any], tax: Taxonomy) -> dict[str, float | None]:
    return {tax.names[i]: _num(float(v)) for i, v in enumerate(values)}


def report_dict(
    facts: dict[str, Any],
    data: TrainingSet,
    trained: TrainResult,
    validation: ValidationReport | None,
    tax: Taxonomy,
) -> dict[str, Any]:
    """The JSON report (module doc)."""
    norm = facts["normalization"]
    options = facts["train_options"]
    report: dict[str, Any] = {
        "format": FORMAT,
        **{k: facts[k] for k in ("semfuse", "command", "base", "geometry", "range_image")},
        "runs": [_run_entry(r) for r in data.runs],
        "pseudo_labels": _pseudo_labels(data, tax),
        "selection": {
            "min_confidence": facts["min_confidence"],
            "propagation": dataclasses.asdict(facts["propagation"]),
        },
        "training": {
            **dataclasses.asdict(options),
            "images": data.size,
            "scans": data.num_scans,
            "class_weights": _per_class(trained.class_weights, tax),
            "seconds": round(trained.seconds, 1),
            "curve": [dataclasses.asdict(e) for e in trained.curve],
        },
        "normalization": {
            "channels": list(norm.channels),
            "mean": [round(v, 6) for v in norm.mean],
            "std": [round(v, 6) for v in norm.std],
        },
        "warm_start_max_abs_diff": facts["warm_start_max_abs_diff"],
        "export_max_abs_diff": facts["export_max_abs_diff"],
        "validation": _validation(validation, tax),
        "reliability": {k: round(v, 4) for k, v in facts["reliability"].items()},
        "reliability_source": facts["reliability_source"],
        "machine": {
            "cores": facts["cores"],
            "load_average_start": [round(v, 2) for v in facts["load_average"]["start"]],
            "load_average_end": [round(v, 2) for v in facts["load_average"]["end"]],
            "versions": facts["versions"],
        },
        "wall_s": round(facts["wall_s"], 1),
    }
    return report


def _run_entry(r: Any) -> dict[str, Any]:
    """One training run in the report: its folder, log, scans and channel statistics."""
    return {
        "run": str(r.run.root),
        "log": r.run.log_name,
        "clouds": len(r.run.clouds),
        "scans_used": r.scans,
        "propagated": r.propagated,
        "vote_voxels": r.votes_voxels,
        "statistics": {
            "mean": [round(float(v), 5) for v in r.statistics.mean],
            "std": [round(float(v), 5) for v in r.statistics.std],
            "pixels": int(r.statistics.count),
        },
    }


def _pseudo_labels(data: TrainingSet, tax: Taxonomy) -> dict[str, Any]:
    tally = data.tally()
    classes: dict[str, Any] = {}
    for i, name in enumerate(tax.names):
        row: dict[str, Any] = {k: int(tally.points[j, i]) for j, k in enumerate(KINDS)}
        row["total"] = int(tally.points[:, i].sum())
        if tally.has_truth:
            prec = {}
            for j, k in enumerate(KINDS):
                checked = tally.checked[j, i]
                prec[k] = _num(tally.correct[j, i] / checked) if checked else None
            checked = tally.checked[:, i].sum()
            prec["all"] = _num(tally.correct[:, i].sum() / checked) if checked else None
            row["precision"] = prec
            row["checked"] = int(checked)
        classes[name] = row
    return {
        "with_truth": tally.has_truth,
        "classes": classes,
        "pixels": _per_class(data.class_pixels.sum(axis=0).astype(float), tax),
    }


def _validation(validation: ValidationReport | None, tax: Taxonomy) -> dict[str, Any] | None:
    if validation is None:
        return None
    sources = {}
    for name, s in validation.sources.items():
        sources[name] = {
            **{
                sub: {
                    "paper_miou": _num(sc.paper_miou),
                    "miou": _num(sc.miou),
                    "points": sc.points,
                    "iou": _per_class(sc.iou, tax),
                }
                for sub, sc in s.subsets.items()
            },
            "precision": _per_class(s.precision, tax),
        }
    return {
        "run": validation.run,
        "reference": validation.reference,
        "scans": validation.scans,
        "sources": sources,
    }


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f}"


def card_markdown(report: dict[str, Any], tax: Taxonomy) -> str:
    """``MODEL_CARD.md`` from the report."""
    out = [
        "# Model card: adapted LiDAR segmentation",
        "",
        f"Made by `semfuse adapt` (semfuse {report['semfuse']}) from `{report['base']}`: the "
        "network fine-tuned on pseudo-labels of the runs below (fused labels the cameras "
        "vouched for, propagated through the map to the points out of their view). Use it "
        "with `models.lidar_segmentation: <this folder>/manifest.yaml`.",
        "",
        "```",
        report["command"] or "semfuse adapt",
        "```",
        "",
        "## Training runs",
        "",
        f"LiDAR: {report['geometry']}; range image {report['range_image'][0]} x "
        f"{report['range_image'][1]}.",
        "",
        "| run | log | clouds | scans used | propagation | voxels with votes |",
        "|---|---|---|---|---|---|",
    ]
    for r in report["runs"]:
        prop = "yes" if r["propagated"] else "no (no map frame)"
        out.append(
            f"| {r['run']} | {r['log']} | {r['clouds']} | {r['scans_used']} | {prop} | "
            f"{r['vote_voxels']} |"
        )
    out += _pseudo_label_table(report)
    out += _training_section(report)
    out += _validation_section(report, tax)
    out += _reliability_section(report)
    out += _machine_section(report)
    return "\n".join(out) + "\n"


def _pseudo_label_table(report: dict[str, Any]) -> list[str]:
    pl = report["pseudo_labels"]
    sel = report["selection"]
    prop = sel["propagation"]
    lines = [
        "",
        "## Pseudo-labels",
        "",
        f"Points in a camera's view with `1 - H >= {sel['min_confidence']}` whose image "
        "label is the fused label, and either the LiDAR agrees or the image alone is "
        f"confident; propagated through {prop['voxel_size']} m voxels with at least "
        f"{prop['min_votes']} votes, {100 * prop['min_purity']:.0f} % of one class "
        f"(dynamic classes within {prop['dynamic_window_ns'] / 1e9:g} s).",
        "",
    ]
    truth = pl["with_truth"]
    head = "| class | " + " | ".join(_KIND_NAMES[k] for k in KINDS) + " | total |"
    rule = "|---|" + "---|" * (len(KINDS) + 1)
    if truth:
        head += " precision % (" + ", ".join(_KIND_NAMES[k] for k in KINDS) + "; all) |"
        rule += "---|"
    lines += [head, rule]
    for name, row in pl["classes"].items():
        if not row["total"]:
            continue
        cells = " | ".join(f"{row[k]:,}" for k in KINDS)
        line = f"| {name} | {cells} | {row['total']:,} |"
        if truth:
            p = row["precision"]
            line += " " + ", ".join(_pct(p[k]) for k in KINDS) + f"; **{_pct(p['all'])}** |"
        lines.append(line)
    if truth:
        lines += [
            "",
            "Precision: against the annotated map beside each run's log (voxels with a label).",
        ]
    else:
        lines += ["", "No annotated map beside the runs' logs: precision not measured."]
    return lines


def _training_section(report: dict[str, Any]) -> list[str]:
    t = report["training"]
    n = report["normalization"]
    lines = [
        "",
        "## Training",
        "",
        f"{t['epochs']} epoch(s) of {t['scans']} scans each ({t['images']} images: the "
        f"scans' subsampling phases), batch {t['batch']}, AdamW "
        f"(one-cycle, max learning rate {t['lr']:g}), seed {t['seed']}, {t['threads']} "
        f"torch thread(s): {t['seconds']:.0f} s. Warm start from the base model (max "
        f"difference to onnxruntime {report['warm_start_max_abs_diff']:.2g}); export check "
        f"{report['export_max_abs_diff']:.2g}.",
        "",
        "| epoch | loss | pixel accuracy % | seconds |",
        "|---|---|---|---|",
    ]
    for e in t["curve"]:
        lines.append(
            f"| {e['epoch']} | {e['loss']:.4f} | {100 * e['pixel_accuracy']:.1f} | "
            f"{e['seconds']:.0f} |"
        )
    mean = ", ".join(f"{m:.4g}/{s:.4g}" for m, s in zip(n["mean"], n["std"], strict=True))
    lines += [
        "",
        f"Normalization (mean/std of {', '.join(n['channels'])}): {mean}, the training "
        "runs' own; `adapt_normalization: true`, so `process` adapts z and intensity to each "
        "log, as training did per run.",
    ]
    return lines


def _validation_section(report: dict[str, Any], tax: Taxonomy) -> list[str]:
    v = report["validation"]
    if v is None:
        return ["", "## Before / after", "", "No --val run given: nothing measured."]
    lines = [
        "",
        "## Before / after",
        "",
        f"LiDAR-only labels of every valid point of {v['scans']} scans of `{v['run']}`, "
        f"against its {v['reference']}. IoU % ; Mean (paper) over "
        f"{', '.join(PAPER_CLASSES)}.",
        "",
        "| source | Mean (paper), all | in FoV | outside FoV | mIoU (all classes), all |",
        "|---|---|---|---|---|",
    ]
    for name, s in v["sources"].items():
        lines.append(
            f"| {_SOURCE_NAMES.get(name, name)} | {_pct(s['all']['paper_miou'])} | "
            f"{_pct(s['in_fov']['paper_miou'])} | {_pct(s['outside_fov']['paper_miou'])} | "
            f"{_pct(s['all']['miou'])} |"
        )
    for sub in ("all", "outside_fov"):
        title = "all points" if sub == "all" else "outside the cameras' view"
        classes = [
            c for c in tax.names if any(s[sub]["iou"][c] is not None for s in v["sources"].values())
        ]
        lines += ["", f"IoU % per class, {title}:", ""]
        lines.append("| source | " + " | ".join(classes) + " |")
        lines.append("|---|" + "---|" * len(classes))
        for name, s in v["sources"].items():
            cells = " | ".join(_pct(s[sub]["iou"][c]) for c in classes)
            lines.append(f"| {_SOURCE_NAMES.get(name, name)} | {cells} |")
    return lines


def _reliability_section(report: dict[str, Any]) -> list[str]:
    r = report["reliability"]
    return [
        "",
        "## Reliability prior",
        "",
        f"`reliability` in the manifest: the per-class precision measured on "
        f"{report['reliability_source']}, shrunk by 1000 points of evidence "
        "(`r_c = tp_c / (n_c + 1000)`; see docs/models.md).",
        "",
        "| " + " | ".join(r) + " |",
        "|" + "---|" * len(r),
        "| " + " | ".join(f"{v:.2f}" for v in r.values()) + " |",
    ]


def _machine_section(report: dict[str, Any]) -> list[str]:
    m = report["machine"]
    v = m["versions"]
    return [
        "",
        "## Machine",
        "",
        f"{report['wall_s']:.0f} s wall time in all, on {m['cores']} cores; load average "
        f"(1, 5, 15 min) {m['load_average_start']} at the start, {m['load_average_end']} at "
        f"the end (a shared machine runs slower). Python {v['python']}, torch {v['torch']}, "
        f"onnxruntime {v['onnxruntime']}, numpy {v['numpy']}; {v['platform']}.",
    ]
