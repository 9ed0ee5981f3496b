"""Before and after: the base and the adapted LiDAR network on a validation run.

Both models label every valid point of every scan of the ``--val`` run on their own
(LiDAR-only, as ``process`` writes ``label_lidar``), through onnxruntime, with the paper's
normalization adapted to the val log (the statistics its run recorded in ``run.json``, the
same ``process`` would compute again). The labels are scored against

* the annotated map (``--ground-truth``, or ``<log stem>.ply`` beside the val log, as
  ``evaluate`` finds it): IoU as in ``semfuse evaluate`` (paper Sec. IV-B), over all
  points, inside and outside the cameras' view;
* or, without a map, the val run's own pseudo-labels (propagated ones included): then the
  figures say how well the network reproduces what the cameras would tell it.

The same pass gives the adapted model's **reliability prior**: its per-class precision
(of the points it labels ``c``, the share that is ``c``), shrunk towards 0 by a pseudo-count
of ``prior_points`` points as in ``scripts/measure_lidar_reliability.py``
(``r_c = tp_c / (n_c + k)``). The precision is measured against the val run's
**pseudo-labels** whenever there are any (the points whose pseudo-label it predicted), even
where an annotated map exists: the prior is what ``process`` will trust the model with on
a user's flights, so it is measured as a user can measure it, and the map that scores the
result does not also set the prior (that would fit it to the test). A model label is
scored twice: as the network's argmax and as ``process`` will label the point with that
prior (``argmax_c r_c p_c``, see ``models/reliability.py``).

Example::

    report = evaluate_models(run, {"base": base, "adapted": adapted}, truth, labeler)
    report.sources["adapted"].all_points.paper_miou
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from semfuse_cli._arrays import F32, F64, I64, U8, Bool
from semfuse_cli.adaptation.dataset import RunLabeler
from semfuse_cli.adaptation.runs import AdaptRun, check_pairing, paired_scans, read_cloud
from semfuse_cli.evaluation import AnnotatedMap, ConfusionMatrix
from semfuse_cli.evaluation.config import PAPER_CLASSES
from semfuse_cli.models import LidarSegmentationModel
from semfuse_cli.taxonomy import Taxonomy

#: Called as (done, total) per scan.
Progress = Callable[[int, int], None]
SUBSETS = ("all", "in_fov", "outside_fov")


@dataclass(frozen=True, slots=True)
class SubsetScores:
    """IoU of one source on one subset of the points."""

    iou: F64
    miou: float
    paper_miou: float
    points: int

    @classmethod
    def of(cls, cm: ConfusionMatrix, paper: Sequence[int]) -> SubsetScores:
        return cls(cm.iou(), cm.miou(), cm.miou(paper), cm.total)


@dataclass(frozen=True, slots=True)
class SourceScores:
    """A source's scores per subset (:data:`SUBSETS`) and its per-class precision
    (``(C,)``, NaN for classes it never predicted on a point with a reference), with the
    counts behind it: against the pseudo-labels when there were any, else the map
    (``precision_reference``: ``pseudo-labels`` or ``annotated map``)."""

    subsets: Mapping[str, SubsetScores]
    precision: F64
    predicted: I64
    correct: I64
    precision_reference: str = "annotated map"

    @property
    def all_points(self) -> SubsetScores:
        return self.subsets["all"]


@dataclass(frozen=True, slots=True)
class ValidationReport:
    """Scores of every source on the val run; ``reference`` says what they were scored
    against: ``annotated map <path>`` or ``pseudo-labels``."""

    run: str
    reference: str
    scans: int
    sources: Mapping[str, SourceScores] = field(default_factory=dict)


def reliability_prior(correct: I64, predicted: I64, prior_points: float) -> F64:
    """``(C,)`` shrunk precision ``tp_c / (n_c + k)`` (0 for classes never predicted)."""
    return correct / (predicted + float(prior_points))


class _Scorer:
    """Confusion matrices of one source on the three subsets, and against the
    pseudo-labels (the precision's reference, when given)."""

    def __init__(self, c: int) -> None:
        self.c = c
        self.cms = {s: ConfusionMatrix(c) for s in SUBSETS}
        self.pseudo: ConfusionMatrix | None = None

    def add(
        self,
        truth: U8,
        pred: U8,
        fov: Bool,
        pseudo: U8 | None = None,
    ) -> None:
        self.cms["all"].add(truth, pred)
        self.cms["in_fov"].add(truth[fov], pred[fov])
        self.cms["outside_fov"].add(truth[~fov], pred[~fov])
        if pseudo is not None:
            self.pseudo = self.pseudo or ConfusionMatrix(self.c)
            self.pseudo.add(pseudo, pred)

    def result(self, paper: Sequence[int]) -> SourceScores:
        by_pseudo = self.pseudo is not None and self.pseudo.total > 0
        cm = self.pseudo if by_pseudo and self.pseudo is not None else self.cms["all"]
        counts = cm.counts[:, : self.c]
        predicted = counts.sum(axis=0).astype(np.int64)
        correct = np.diagonal(counts).astype(np.int64)
        with np.errstate(invalid="ignore", divide="ignore"):
            precision = np.where(predicted > 0, correct / np.maximum(predicted, 1), np.nan)
        return SourceScores(
            {s: SubsetScores.of(cm, paper) for s, cm in self.cms.items()},
            precision,
            predicted,
            correct,
            "pseudo-labels" if by_pseudo else "annotated map",
        )


def evaluate_models(
    run: AdaptRun,
    models: Mapping[str, LidarSegmentationModel],
    taxonomy: Taxonomy,
    *,
    truth: AnnotatedMap | None,
    labeler: RunLabeler | None,
    priors: Mapping[str, F32] | None = None,
    progress: Progress | None = None,
) -> ValidationReport:
    """Score each model's LiDAR-only labels on the run (module doc). ``priors`` name a
    reliability vector per model: its labels are then also scored as ``<name>+prior``.

    Either ``truth`` or ``labeler`` must be given: the scores' reference is the map when
    there is one, else the pseudo-labels; the precision's is the pseudo-labels whenever
    ``labeler`` is given.
    """
    assert truth is not None or labeler is not None
    c = taxonomy.num_classes
    paper = [taxonomy.id_of(n) for n in PAPER_CLASSES]
    priors = priors or {}
    scorers = {name: _Scorer(c) for name in models}
    scorers.update({f"{name}+prior": _Scorer(c) for name in priors})
    scans = 0
    for done, (cloud, scan) in enumerate(paired_scans(run), 1):
        record = read_cloud(cloud.path)
        valid = check_pairing(record, scan, cloud)
        pseudo = labeler.labels(record, cloud.stamp_ns) if labeler is not None else None
        reference = truth.lookup(record.xyz).labels if truth is not None else pseudo
        assert reference is not None
        for name, model in models.items():
            probs = model.predict(scan)[valid]
            pred = probs.argmax(axis=1).astype(np.uint8)
            scorers[name].add(reference, pred, record.in_fov, pseudo)
            if name in priors:
                ranked = probs * priors[name][None, :]
                pred = ranked.argmax(axis=1).astype(np.uint8)
                scorers[f"{name}+prior"].add(reference, pred, record.in_fov, pseudo)
        scans += 1
        if progress is not None:
            progress(done, len(run.clouds))
    where = f"annotated map {truth.path}" if truth is not None else "pseudo-labels"
    return ValidationReport(
        run=str(run.root),
        reference=where,
        scans=scans,
        sources={name: s.result(paper) for name, s in scorers.items()},
    )
