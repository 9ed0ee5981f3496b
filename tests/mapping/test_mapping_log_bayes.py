"""The log-space Bayes update (paper Sec. III-D, Eq. 6-13) against hand-computed values."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from semfuse_cli.mapping import MapConfig, SemanticVoxelMap, log_bayes_update, log_normalize
from semfuse_cli.mapping.log_bayes import entropy, log_normalize_class_major, log_scores

F32 = NDArray[np.float32]


def naive_bayes_update(prior: F32, likelihood: F32) -> F32:
    """Eq. 6 evaluated directly in float32, as SemanticFusion does."""
    product = (prior * likelihood).astype(np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: F32 = (product / product.sum(dtype=np.float32)).astype(np.float32)
    return out


def test_two_scans_give_the_hand_computed_posterior() -> None:
    first = np.log(np.array([0.7, 0.2, 0.1], dtype=np.float32))
    second = np.log(np.array([0.6, 0.3, 0.1], dtype=np.float32))
    posterior = np.exp(log_bayes_update(first, second))
    # 0.42 : 0.06 : 0.01, normalised by 0.49.
    np.testing.assert_allclose(posterior, [0.42 / 0.49, 0.06 / 0.49, 0.01 / 0.49], rtol=1e-6)


def test_paper_example_naive_product_underflows_log_form_does_not() -> None:
    # Three confident scans that contradict each other (the paper's P(l_i|X_k) ~ 1,
    # P(l_j|X_k+1) ~ 1, the other entries ~ 0). By symmetry the true posterior is uniform.
    tiny = np.float32(1e-30)
    scans = [np.full(3, tiny, dtype=np.float32) for _ in range(3)]
    for k, scan in enumerate(scans):
        scan[k] = 1.0

    naive = scans[0].copy()
    for scan in scans[1:]:
        naive = naive_bayes_update(naive, scan)
    # tiny * tiny underflowed to exactly 0 in float32: class 2 is lost for good, although
    # each step was normalised, and no later evidence brings it back.
    np.testing.assert_array_equal(naive, [0.5, 0.5, 0.0])
    assert naive_bayes_update(naive, np.array([tiny, tiny, 1.0], np.float32))[2] == 0.0

    log_post = np.log(scans[0])
    for scan in scans[1:]:
        log_post = log_bayes_update(log_post, np.log(scan))
    np.testing.assert_allclose(np.exp(log_post), [1 / 3, 1 / 3, 1 / 3], rtol=1e-6)
    recovered = log_bayes_update(log_post, np.log(np.array([tiny, tiny, 1.0], np.float32)))
    np.testing.assert_allclose(np.exp(recovered), [0.0, 0.0, 1.0], atol=1e-6)

    # The same through the map, with the clamp below the scores' smallest entry.
    voxel_map = SemanticVoxelMap(3, MapConfig(min_probability=1e-30, deque_dtype="float32"))
    point = np.array([[0.1, 0.1, 0.1]], dtype=np.float32)
    for k, scan in enumerate(scans):
        voxel_map.integrate(point, scan[None, :], stamp_ns=k)
    for horizon in ("short", "long"):
        probs, found = voxel_map.query(point, horizon)
        assert found.all()
        np.testing.assert_allclose(probs[0], [1 / 3, 1 / 3, 1 / 3], rtol=1e-6)


def test_unnormalised_naive_product_underflows_to_nan() -> None:
    # Contradicting scans multiplied without the denominator of Eq. 6: after 20 pairs every
    # class-wise product is below float32's range and the normalisation gives 0 / 0.
    votes_i = np.array([0.99, 0.005, 0.005], dtype=np.float32)
    votes_j = np.array([0.005, 0.99, 0.005], dtype=np.float32)
    product = np.ones(3, dtype=np.float32)
    log_sum = np.zeros(3, dtype=np.float32)
    for _ in range(20):
        for votes in (votes_i, votes_j):
            product = product * votes
            log_sum = log_sum + np.log(votes)
    assert (product == 0.0).all()
    with np.errstate(invalid="ignore"):
        assert np.isnan(product / product.sum()).all()
    # The log form keeps every class: the third is 20 * log(0.005 / 0.99) below the others,
    # far beyond float32 probabilities but an ordinary log-probability.
    minor = 20 * np.log(0.005 / 0.99)
    expected = np.array([0.0, 0.0, minor]) - np.logaddexp.reduce([0.0, 0.0, minor])
    np.testing.assert_allclose(log_normalize(log_sum), expected, rtol=1e-5)


def test_eq11_keeps_the_one_apart() -> None:
    # Read with the sum over all classes, Eq. 11 would not normalise: sum = S / (1 + S).
    c = np.array([0.0, -1.0, -2.0], dtype=np.float32)
    s = np.exp(c - c.max()).sum()
    literal = np.exp(c - (c.max() + np.log1p(s)))
    assert abs(literal.sum() - s / (1 + s)) < 1e-6
    assert abs(np.exp(log_normalize(c)).sum() - 1.0) < 1e-6
    np.testing.assert_allclose(np.exp(log_normalize(c)), np.exp(c) / np.exp(c).sum(), rtol=1e-6)


def test_extreme_log_values_stay_finite() -> None:
    c = np.array([[-1e6, -3e5, -2e6]], dtype=np.float32)
    out = log_normalize(c)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, [[-7e5, 0.0, -1.7e6]], rtol=1e-6, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    rows=st.integers(1, 3000),
    classes=st.integers(2, 20),
    scale=st.floats(0.1, 500.0),
)
def test_normalisation_matches_log_softmax(
    seed: int, rows: int, classes: int, scale: float
) -> None:
    rng = np.random.default_rng(seed)
    c = (rng.normal(size=(rows, classes)) * scale).astype(np.float32)
    ref = c.astype(np.float64) - np.logaddexp.reduce(c.astype(np.float64), axis=1, keepdims=True)
    out = log_normalize(c)
    assert out.dtype == np.float32 and out.shape == c.shape
    np.testing.assert_allclose(out, ref, rtol=1e-5, atol=1e-5 * scale)
    np.testing.assert_allclose(
        log_normalize_class_major(np.ascontiguousarray(c.T)).T, out, rtol=1e-6, atol=1e-6 * scale
    )
    np.testing.assert_allclose(np.exp(out).sum(axis=1), 1.0, rtol=1e-5)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shift=st.floats(-50.0, 50.0))
def test_update_ignores_per_observation_constants(seed: int, shift: float) -> None:
    rng = np.random.default_rng(seed)
    prior = log_normalize(rng.normal(size=(8, 5)).astype(np.float32))
    obs = rng.normal(size=(8, 5)).astype(np.float32)
    np.testing.assert_allclose(
        log_bayes_update(prior, obs + np.float32(shift)),
        log_bayes_update(prior, obs),
        atol=2e-5,
    )


def test_log_scores_clamps_before_the_logarithm() -> None:
    out = log_scores(np.array([[0.0, 1.0, 1e-9]], dtype=np.float32), 1e-6)
    np.testing.assert_allclose(out, [[np.log(1e-6), 0.0, np.log(1e-6)]], rtol=1e-6)


def test_entropy_of_uniform_and_one_hot() -> None:
    uniform = np.full((1, 4), np.log(0.25), dtype=np.float32)
    one_hot = log_normalize(np.array([[0.0, -200.0, -200.0, -200.0]], dtype=np.float32))
    np.testing.assert_allclose(entropy(uniform), [np.log(4.0)], rtol=1e-6)
    np.testing.assert_allclose(entropy(one_hot), [0.0], atol=1e-6)
