"""The numerically stable log-space Bayes update of paper Sec. III-D.

Eq. 6 fuses independent segmentations by Bayes' rule,
``P(l_i | X_1:k) ∝ P(l_i | X_1:k-1) P(l_i | X_k)``. Multiplying probabilities underflows
(two confident, contradicting scans leave every class near zero), so voxels store
log-probabilities ``L`` and the product becomes a sum (Eq. 7-13 in the paper's LaTeX
numbering, which the project's issue calls "Eq. 6-11"):

* Eq. 7-8: ``L_i,1:k-1 = log P(l_i | X_1:k-1)``, ``L_i,k = log P(l_i | X_k)``;
* Eq. 9:   ``C_i = L_i,1:k-1 + L_i,k``;
* Eq. 10:  ``M = max_i C_i``;
* Eq. 11:  ``N = log(1 + Σ_j exp(C_j - M))``;
* Eq. 12:  ``L_i,1:k = C_i - (M + N)``;
* Eq. 13:  ``P(l_i | X_1:k) = exp(L_i,1:k)`` (only when probabilities are read out).

In Eq. 11 the ``1`` is the term of the maximising class, ``exp(C_argmax - M) = 1``, and the
sum runs over the other classes: with the sum over all classes the result would not
normalise (the probabilities would sum to ``S / (1 + S)`` with ``S >= 1``). Since
``exp(0)`` is exactly 1 in floating point, ``N`` is evaluated as the logarithm of the full sum,
which equals ``log(1 + Σ_{j≠argmax})``.
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F32


def log_normalize(c: F32) -> F32:
    """Normalise unnormalised log-probabilities over the last axis (Eq. 10-12).

    Args:
        c: ``(..., C)`` unnormalised log-probabilities ``C_i``, all finite.

    Returns:
        ``(..., C) float32`` ``L_i = C_i - (M + N)``; ``exp`` of it sums to 1 over classes.
    """
    c = np.asarray(c, dtype=np.float32)
    if c.ndim == 2 and c.shape[0] > c.shape[1]:
        # numpy reduces a long axis of short rows slowly; normalising the class-major
        # transpose and transposing back is about twice as fast.
        return np.ascontiguousarray(log_normalize_class_major(np.ascontiguousarray(c.T)).T)
    return _normalize(c, axis=-1)


def log_normalize_class_major(c: F32) -> F32:
    """:func:`log_normalize` for class-major ``(C, ...)`` input, normalising over axis 0."""
    return _normalize(np.asarray(c, dtype=np.float32), axis=0)


def _normalize(c: F32, axis: int) -> F32:
    m = c.max(axis=axis, keepdims=True)  # Eq. 10
    shifted = c - m
    # Eq. 11: the maximising class contributes exp(0) = 1 exactly, the "1 +" of the paper.
    n = np.log(np.exp(shifted).sum(axis=axis, keepdims=True, dtype=np.float32))
    out: F32 = shifted - n  # Eq. 12: C - (M + N)
    return out


def log_bayes_update(prior: F32, measurement: F32) -> F32:
    """One recursive Bayes step in log space (Eq. 9-12).

    Args:
        prior: ``(..., C) float32`` ``L_1:k-1``, the fused log-probabilities so far.
        measurement: ``(..., C) float32`` ``L_k``, log-probabilities of the new observation.

    Returns:
        ``(..., C) float32`` normalised ``L_1:k``.
    """
    return log_normalize(np.add(prior, measurement, dtype=np.float32))


def log_scores(scores: F32, min_probability: float) -> F32:
    """Clamped logarithm of class scores (Eq. 7-8): ``log(max(p, min_probability))``.

    Args:
        scores: soft-max probabilities of any shape (any positive scale per point works:
            a constant factor cancels in the normalisation).
        min_probability: lower clamp, keeps a zero score finite.

    Returns:
        ``float32`` log-scores, a new array.
    """
    out = np.maximum(scores, np.float32(min_probability), dtype=np.float32)
    np.log(out, out=out)
    return out


def entropy(log_probs: F32) -> F32:
    """Shannon entropy in nats of normalised log-probabilities over the last axis.

    Args:
        log_probs: ``(..., C) float32`` normalised log-probabilities.

    Returns:
        ``(...,) float32`` ``-Σ_i P_i L_i``, between 0 and ``log C``.
    """
    lp = np.asarray(log_probs, dtype=np.float32)
    h = -(np.exp(lp) * lp).sum(axis=-1, dtype=np.float32)
    out: F32 = np.maximum(h, np.float32(0.0)).astype(np.float32, copy=False)
    return out
