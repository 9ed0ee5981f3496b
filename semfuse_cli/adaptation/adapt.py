"""``semfuse adapt``: label propagation, from a user's processed flights to a LiDAR model.

The recipe:

1. check the output folder and the runs (finished, with a LiDAR, cameras that saw points,
   one LiDAR geometry), and the base model (semfuse's LiDAR architecture);
2. build the training set: pseudo-labels in the cameras' view, propagated through the map
   to the points out of it, on range images re-read from the logs (:mod:`.dataset`);
3. load the base model's weights into the torch network and check it against onnxruntime;
4. fine-tune (:mod:`.train`);
5. export ONNX, check it against torch (:mod:`.export`);
6. before/after on the ``--val`` run, and the model's reliability prior (:mod:`.evaluate`);
7. write ``model.onnx``, ``manifest.yaml``, ``MODEL_CARD.md`` and ``adapt.json``
   (:mod:`.output`, :mod:`.card`).

torch is imported by the modules this one imports: import this module only after
:func:`~semfuse_cli.adaptation.errors.require_torch`.

Example::

    result = adapt(AdaptOptions(runs=(Path("runs/f1"), Path("runs/f2")), out=Path("my_lidar")))
    result.manifest  # my_lidar/manifest.yaml
"""

from __future__ import annotations

import os
import platform
import shlex
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from semfuse_cli import __version__
from semfuse_cli.adaptation.card import card_markdown, report_dict
from semfuse_cli.adaptation.dataset import RangeSpec, RunLabeler, TrainingSet, build_training_set
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.evaluate import (
    ValidationReport,
    evaluate_models,
    reliability_prior,
)
from semfuse_cli.adaptation.export import export_onnx, manifest_text
from semfuse_cli.adaptation.net import LidarNet, load_onnx_weights
from semfuse_cli.adaptation.output import check_output_dir, start_output_dir
from semfuse_cli.adaptation.propagation import PropagationConfig
from semfuse_cli.adaptation.pseudo_labels import SelectionRule
from semfuse_cli.adaptation.runs import (
    AdaptRun,
    LidarGeometry,
    first_scan,
    iter_log_scans,
    lidar_geometry,
    open_adapt_run,
)
from semfuse_cli.adaptation.train import TrainOptions, TrainResult, fine_tune
from semfuse_cli.evaluation import AnnotatedMap, load_annotated_map
from semfuse_cli.export import copy_file_atomic, write_json_atomic, write_text_atomic
from semfuse_cli.models import LidarSegmentationModel, load_lidar_segmentation_model
from semfuse_cli.models.catalog import bundled_manifest
from semfuse_cli.models.lidar_input import Normalization
from semfuse_cli.models.manifest import LIDAR_CHANNELS
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

#: (stage, done, total): stages "votes <run>", "images <run>", "epoch <k>/<n>", "validate".
Progress = Callable[[str, int, int], None]
#: Points of evidence a class's precision is shrunk with (``r_c = tp_c / (n_c + k)``).
PRIOR_POINTS = 1000.0


@dataclass(frozen=True, slots=True)
class AdaptOptions:
    """What ``semfuse adapt`` was asked: its options."""

    runs: tuple[Path, ...]
    out: Path
    base: Path | None = None
    epochs: int = 10
    min_confidence: float = 0.7
    val: Path | None = None
    ground_truth: Path | None = None
    overwrite: bool = False
    batch: int = 8
    threads: int = 1
    seed: int = 0

    def command(self) -> str:
        """The command line that asks for these options (for the card)."""
        words = ["semfuse", "adapt", *map(str, self.runs), "-o", str(self.out)]
        if self.base is not None:
            words += ["--base", str(self.base)]
        words += ["--epochs", str(self.epochs), "--min-confidence", f"{self.min_confidence:g}"]
        if self.val is not None:
            words += ["--val", str(self.val)]
        if self.ground_truth is not None:
            words += ["--ground-truth", str(self.ground_truth)]
        words += ["--batch", str(self.batch), "--threads", str(self.threads)]
        words += ["--seed", str(self.seed)]
        if self.overwrite:
            words.append("--overwrite")
        return " ".join(shlex.quote(w) for w in words)

    def base_manifest(self) -> Path:
        """``--base``, or the sim set's bundled LiDAR model."""
        return self.base or bundled_manifest("lidar_segmentation", "sim")


@dataclass(slots=True)
class AdaptResult:
    """What ``adapt`` wrote, the report behind the card and the notes to show."""

    out: Path
    manifest: Path
    card: Path
    report: dict[str, Any]
    notes: list[str] = field(default_factory=list)


def adapt(options: AdaptOptions, progress: Progress | None = None) -> AdaptResult:
    """Train the LiDAR network on the runs' pseudo-labels and write the model (module doc).

    Raises:
        AdaptationError: unusable runs, base model or output folder (one sentence each).
        RunFolderError: a run that is no finished run folder.
    """
    started = time.perf_counter()
    load_start = os.getloadavg()
    tax = load_taxonomy()
    train_options = TrainOptions(
        epochs=options.epochs, batch=options.batch, threads=options.threads, seed=options.seed
    )
    SelectionRule(options.min_confidence)  # a bad value fails before any work
    check_output_dir(options.out, overwrite=options.overwrite)
    runs, val, notes = _open_runs(options)
    geometry = _check_geometry([*runs, *([val] if val is not None else [])])
    base = _load_base(options.base_manifest(), tax)
    spec = base.spec
    rng_spec = RangeSpec(spec.height, spec.width, spec.fov_up_deg, spec.fov_down_deg)
    workdir = Path(tempfile.mkdtemp(prefix="semfuse-adapt-"))
    try:
        truths = [_truth_beside_log(r) for r in runs]
        with build_training_set(
            runs,
            rng_spec,
            lambda r: SelectionRule(options.min_confidence, r.w_img),
            PropagationConfig(),
            truth=truths,
            num_classes=tax.num_classes,
            progress=progress,
            workdir=workdir,
        ) as data:
            report = _train_and_write(
                options,
                data,
                base=base,
                val=val,
                geometry=geometry,
                train_options=train_options,
                workdir=workdir,
                clock=(started, load_start),
                progress=progress,
            )
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    out = options.out
    return AdaptResult(out, out / "manifest.yaml", out / "MODEL_CARD.md", report, notes)


def _train_and_write(
    options: AdaptOptions,
    data: Any,
    *,
    base: Any,
    val: AdaptRun | None,
    geometry: Any,
    train_options: TrainOptions,
    workdir: Path,
    clock: tuple[float, tuple[float, float, float]],
    progress: Progress | None,
) -> dict[str, Any]:
    """Warm start, fine-tune, export, validate (the reliability prior) and write the
    model, manifest, card and report into ``options.out``; the report."""
    tax = load_taxonomy()
    spec = base.spec
    shape = (1, len(LIDAR_CHANNELS), spec.height, spec.width)
    net, warm_diff = _warm_start(base, data, shape, tax)
    mean, std, pooled = data.normalization_arrays(spec.adapt_channels)

    def step(epoch: int, done: int, total: int, loss: float) -> None:
        if progress is not None:
            progress(f"epoch {epoch}/{train_options.epochs}", done, total)

    trained = fine_tune(net, data, mean, std, options=train_options, progress=step)
    norm = Normalization(
        LIDAR_CHANNELS, tuple(map(float, pooled.mean)), tuple(map(float, pooled.std))
    )
    export_diff = export_onnx(net, shape, workdir / "model.onnx")
    interim = workdir / "manifest.yaml"
    write_text_atomic(interim, _manifest(options, base, norm, None, tax))
    adapted = load_lidar_segmentation_model(interim, taxonomy=tax)
    validation, prior = _validate(
        options,
        val=val,
        base=base,
        adapted=adapted,
        trained=trained,
        tax=tax,
        progress=progress,
    )
    reliability = {tax.names[i]: float(prior[i]) for i in range(tax.num_classes)}
    manifest = _manifest(options, base, norm, reliability, tax)
    facts = _facts(
        options,
        base=base,
        geometry=geometry,
        train_options=train_options,
        diffs=(warm_diff, export_diff),
        norm=norm,
        reliability=reliability,
        validation=validation,
        clock=clock,
    )
    report = report_dict(facts, data, trained, validation, tax)
    card = card_markdown(report, tax)
    _write_outputs(options.out, workdir / "model.onnx", manifest, card, report)
    return report


def _facts(
    options: AdaptOptions,
    *,
    base: Any,
    geometry: Any,
    train_options: TrainOptions,
    diffs: tuple[float, float],
    norm: Normalization,
    reliability: dict[str, float],
    validation: Any,
    clock: tuple[float, tuple[float, float, float]],
) -> dict[str, Any]:
    """What the card and the report say of how the model was made."""
    spec = base.spec
    started, load_start = clock
    return {
        "semfuse": __version__,
        "command": options.command(),
        "base": str(base.manifest.path),
        "geometry": geometry.describe(),
        "range_image": [spec.height, spec.width],
        "min_confidence": options.min_confidence,
        "propagation": PropagationConfig(),
        "train_options": train_options,
        "warm_start_max_abs_diff": diffs[0],
        "export_max_abs_diff": diffs[1],
        "normalization": norm,
        "reliability": reliability,
        "reliability_source": _prior_source(validation),
        "versions": _versions(),
        "load_average": {"start": load_start, "end": os.getloadavg()},
        "cores": os.cpu_count(),
        "wall_s": time.perf_counter() - started,
    }


def _open_runs(options: AdaptOptions) -> tuple[list[AdaptRun], AdaptRun | None, list[str]]:
    if not options.runs:
        raise AdaptationError("give at least one run folder to adapt on (semfuse adapt RUN ...).")
    runs = [open_adapt_run(p) for p in options.runs]
    roots = [r.root.resolve() for r in runs]
    if len(set(roots)) != len(roots):
        raise AdaptationError("a run is given twice; name each training run once.")
    for run in runs:
        if run.points_in_fov == 0:
            raise AdaptationError(
                f"{run.root} has no point a camera saw (points_in_camera_fov is 0: a log "
                "without a camera, or the cameras never overlapped the LiDAR), so it has no "
                "pseudo-labels; semfuse adapt learns from runs of logs with LiDAR and camera."
            )
    val = open_adapt_run(options.val) if options.val is not None else None
    if val is not None and val.root.resolve() in roots:
        raise AdaptationError(
            f"--val {val.root} is also a training run; validate on a run adapt does not "
            "train on, or leave --val out."
        )
    notes = [r.warning for r in [*runs, *([val] if val else [])] if r.warning]
    return runs, val, notes


def _check_geometry(runs: Sequence[AdaptRun]) -> LidarGeometry:
    """The one LiDAR geometry of all runs.

    Raises:
        AdaptationError: runs whose LiDARs differ in beams or columns.
    """
    found = [(r, lidar_geometry(first_scan(r))) for r in runs]
    kinds = {g for _, g in found}
    if len(kinds) > 1:
        listed = "; ".join(f"{r.root}: {g.describe()}" for r, g in found)
        raise AdaptationError(
            f"the runs' LiDARs differ in beams or columns ({listed}); one model is adapted "
            "to one sensor, so give runs of the same LiDAR."
        )
    return found[0][1]


def _load_base(path: Path, tax: Taxonomy) -> LidarSegmentationModel:
    """The base model, checked to be semfuse's LiDAR architecture over the fused classes."""
    model = load_lidar_segmentation_model(path, taxonomy=tax)
    spec = model.spec
    problems = []
    if spec.channels != LIDAR_CHANNELS:
        problems.append(f"its channels are {list(spec.channels)}, not {list(LIDAR_CHANNELS)}")
    if spec.layout != "nchw" or spec.dtype != "float32":
        problems.append(f"its input is {spec.layout} {spec.dtype}, not nchw float32")
    mapping = model.class_mapping
    if mapping.num_model_classes != tax.num_classes or not mapping.is_identity(tax.num_classes):
        problems.append("its classes are not the fused classes in order")
    if spec.height % 4 or spec.width % 4:
        problems.append(f"its range image {spec.height} x {spec.width} is no multiple of 4")
    if problems:
        raise AdaptationError(
            f"--base {path} is not a model semfuse adapt can fine-tune: {'; '.join(problems)}. "
            "Pass the bundled LiDAR model (the default) or an earlier adapt output."
        )
    return model


def _warm_start(
    base: LidarSegmentationModel, data: TrainingSet, shape: tuple[int, ...], tax: Taxonomy
) -> tuple[LidarNet, float]:
    """The torch network with the base model's weights, and its max abs difference from
    onnxruntime on the first training image (with the base's normalization)."""
    net = LidarNet(tax.num_classes)
    load_onnx_weights(net, base.manifest.onnx_path, shape)
    norm = base.normalization
    mean = np.asarray(norm.mean, np.float32)[:, None, None]
    std = np.asarray(norm.std, np.float32)[:, None, None]
    tensor = ((data.x[0] - mean) / std * data.valid[0][None]).astype(np.float32)[None]
    want = base.run(tensor)
    got_t = net.eval()(torch.from_numpy(tensor))
    got = got_t.detach().numpy()
    logits = next(iter(want.values()))
    diff = float(np.max(np.abs(got - logits)))
    if not diff <= 1e-3 * max(float(np.max(np.abs(logits))), 1.0):
        raise AdaptationError(
            f"the base model's weights do not reproduce it in the LiDAR network (max "
            f"difference {diff:.3g}); --base must be semfuse's LiDAR architecture."
        )
    return net, diff


def _truth_beside_log(run: AdaptRun) -> AnnotatedMap | None:
    """The annotated map beside the run's log (``<log stem>.ply``, as ``simulate`` writes
    it), for the pseudo-label check; None when there is none or it does not load."""
    from semfuse_cli.errors import SemfuseError

    log = run.log_files[0]
    candidate = log.with_suffix(".ply") if log.suffix else log.parent / f"{log.name}.ply"
    if not candidate.is_file():
        return None
    try:
        return load_annotated_map(candidate)
    except SemfuseError:
        return None


def _validate(
    options: AdaptOptions,
    *,
    val: AdaptRun | None,
    base: LidarSegmentationModel,
    adapted: LidarSegmentationModel,
    trained: TrainResult,
    tax: Taxonomy,
    progress: Progress | None,
) -> tuple[ValidationReport | None, np.ndarray[Any, np.dtype[np.float64]]]:
    """Before/after on the val run and the reliability prior (the precision against the
    val run's pseudo-labels, :mod:`.evaluate`), or without a val run the prior from the last
    epoch's training pixels."""
    if val is None:
        counts = trained.last_epoch_counts
        prior = reliability_prior(np.diagonal(counts), counts.sum(axis=0), PRIOR_POINTS)
        return None, prior
    truth = (
        load_annotated_map(options.ground_truth)
        if options.ground_truth is not None
        else _truth_beside_log(val)
    )
    labeler = None
    if truth is None and val.points_in_fov == 0:
        raise AdaptationError(
            f"--val {val.root} has no annotated map (--ground-truth) and no point a "
            "camera saw, so there is nothing to validate against."
        )
    if val.points_in_fov > 0:  # the prior's reference, and the scores' without a map
        labeler = RunLabeler(
            val,
            SelectionRule(options.min_confidence, val.w_img),
            PropagationConfig(),
            tax.num_classes,
        )
    stats = val.adaptation
    if stats is None:  # an older run.json: the statistics of the whole val log
        stats = adapted.statistics(iter_log_scans(val))
    models = {"base": _adapted(base, stats), "adapted": _adapted(adapted, stats)}

    def tick(done: int, total: int) -> None:
        if progress is not None:
            progress("validate", done, total)

    first = evaluate_models(val, models, tax, truth=truth, labeler=labeler, progress=tick)
    scores = first.sources["adapted"]
    prior = reliability_prior(scores.correct, scores.predicted, PRIOR_POINTS)
    # The adapted model once more, with the prior applied: what `process` will label.
    again = evaluate_models(
        val,
        {"adapted": models["adapted"]},
        tax,
        truth=truth,
        labeler=labeler,
        priors={"adapted": prior.astype(np.float32)},
        progress=tick,
    )
    sources = {**first.sources, "adapted+prior": again.sources["adapted+prior"]}
    report = ValidationReport(first.run, first.reference, first.scans, sources)
    return report, prior


def _adapted(model: LidarSegmentationModel, stats: Any) -> LidarSegmentationModel:
    return model.adapted(stats) if model.spec.adapt_normalization else model


def _prior_source(validation: ValidationReport | None) -> str:
    if validation is None:
        return "the training runs' pseudo-labels (last epoch; optimistic: no --val run)"
    reference = validation.sources["adapted"].precision_reference
    if reference == "pseudo-labels":
        return f"the --val run {validation.run}, against its own pseudo-labels"
    return f"the --val run {validation.run}, against its {validation.reference}"


def _manifest(
    options: AdaptOptions,
    base: LidarSegmentationModel,
    norm: Normalization,
    reliability: dict[str, float] | None,
    tax: Taxonomy,
) -> str:
    runs = ", ".join(p.name for p in options.runs)
    return manifest_text(
        base.manifest,
        norm,
        reliability,
        tax,
        name=options.out.name or "adapted_lidar",
        description=(
            f"{base.manifest.name} fine-tuned by semfuse adapt on the pseudo-labels of "
            f"{runs}; mean/std are those runs' own statistics"
        ),
        attribution=(
            f"semfuse adapt {__version__} from {base.manifest.name} "
            f"({base.manifest.attribution or 'no attribution given'})"
        ),
    )


def _write_outputs(out: Path, onnx: Path, manifest: str, card: str, report: dict[str, Any]) -> None:
    """The output folder's files, the marker first and the card last (:mod:`.output`)."""
    start_output_dir(out)
    copy_file_atomic(onnx, out / "model.onnx")
    write_text_atomic(out / "manifest.yaml", manifest)
    write_json_atomic(out / "adapt.json", report)
    write_text_atomic(out / "MODEL_CARD.md", card)


def _versions() -> dict[str, str]:
    import onnxruntime

    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "onnxruntime": onnxruntime.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
    }
