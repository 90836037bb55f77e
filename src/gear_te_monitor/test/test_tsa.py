"""Tests of gear_te_monitor.tsa on synthetic signals whose answers are known analytically."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_te_monitor import tsa as T

M = 3600
N1 = 44
THETA = (np.arange(M) + 0.5) * 2.0 * np.pi / M
EPS = np.finfo(float).eps


def _mesh_signal() -> np.ndarray:
    """Sum of mesh harmonics 44, 88, 132, 1760 with arbitrary amplitudes and phases."""
    return (
        3.0 * np.cos(N1 * THETA + 0.3)
        + 1.2 * np.sin(2 * N1 * THETA - 1.1)
        + 0.4 * np.cos(3 * N1 * THETA + 2.0)
        + 0.05 * np.cos(40 * N1 * THETA)
    )


# --- TSA and accumulator -------------------------------------------------------------------


def test_tsa_of_identical_copies_is_the_copy() -> None:
    x = _mesh_signal()
    np.testing.assert_allclose(T.tsa(np.tile(x, (7, 1))), x, rtol=0, atol=8 * EPS * 4.65)


@pytest.mark.parametrize("n_rev", [1, 4, 16, 64])
def test_tsa_noise_falls_as_one_over_sqrt_r(n_rev: int) -> None:
    rng = np.random.default_rng(1234 + n_rev)
    sigma = 0.01
    x = _mesh_signal()
    revs = x + rng.normal(0.0, sigma, size=(n_rev, M))
    err = T.tsa(revs) - x
    ratio = np.sqrt(np.mean(err**2)) * math.sqrt(n_rev) / sigma
    # rms of M averaged Gaussian samples: relative std 1/sqrt(2M) = 1.2 %; allow 5 sigma.
    assert abs(ratio - 1.0) < 5.0 / math.sqrt(2 * M)


def test_tsa_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        T.tsa(np.zeros(10))
    with pytest.raises(ValueError):
        T.tsa(np.full((2, 3), np.nan))


def test_accumulator_ring_buffer_keeps_last_n() -> None:
    acc = T.TsaAccumulator(3)
    assert acc.count == 0 and not acc.is_full
    with pytest.raises(ValueError):
        _ = acc.mean
    revs = [np.full(8, float(i)) for i in range(5)]
    for i, rev in enumerate(revs):
        acc.add(rev)
        assert acc.count == min(i + 1, 3)
    assert acc.is_full
    np.testing.assert_array_equal(acc.mean, np.full(8, 3.0))  # mean of 2, 3, 4
    np.testing.assert_array_equal(acc.revolutions[:, 0], [2.0, 3.0, 4.0])
    with pytest.raises(ValueError):
        acc.add(np.zeros(9))
    acc.reset()
    assert acc.count == 0 and not acc.is_full
    acc.add(np.full(8, 10.0))
    np.testing.assert_array_equal(acc.mean, np.full(8, 10.0))
    np.testing.assert_array_equal(acc.revolutions, np.full((1, 8), 10.0))


def test_accumulator_partial_mean_matches_tsa() -> None:
    rng = np.random.default_rng(5)
    revs = rng.normal(size=(4, M))
    acc = T.TsaAccumulator(10, n_samples=M)
    for rev in revs:
        acc.add(rev)
    assert not acc.is_full
    np.testing.assert_array_equal(acc.mean, T.tsa(revs))


# --- missing (NaN) samples -----------------------------------------------------------------


def _lossy(revs: np.ndarray, p: float, seed: int) -> np.ndarray:
    """A copy of revs with each sample set to NaN with probability p."""
    out = revs.copy()
    out[np.random.default_rng(seed).random(revs.shape) < p] = np.nan
    return out


def test_tsa_averages_each_sample_over_its_finite_revolutions() -> None:
    rng = np.random.default_rng(21)
    clean = _mesh_signal() + rng.normal(0.0, 0.01, size=(10, M))
    lossy = _lossy(clean, 0.01, 22)
    finite = np.isfinite(lossy)
    assert (~finite).sum() > 200 and finite.any(axis=0).all()
    x = T.tsa(lossy)
    assert np.all(np.isfinite(x))
    full = finite.all(axis=0)
    # Where nothing is missing: exactly the plain mean (same summation order).
    np.testing.assert_array_equal(x[full], clean.mean(axis=0)[full])
    # Elsewhere: the mean of the finite entries (sums of <= 10 terms: 10 eps max|x|).
    for i in np.flatnonzero(~full):
        col = lossy[finite[:, i], i]
        assert abs(x[i] - col.mean()) <= 10 * EPS * np.max(np.abs(col))
    # The TSA of a lossy run differs from the clean TSA by noise only: per sample
    # (1/R_i - 1/R) sum_S n - (1/R) sum_lost n, of variance sigma^2 (1/R_i - 1/R). Its rms
    # over the affected samples is then sigma * sqrt(mean(1/R_i - 1/R)); 5 sigma of the
    # rms estimate (relative std ~ 1/sqrt(2 n)) bounds it from above.
    r_i = finite.sum(axis=0)[~full]
    expected = 0.01 * math.sqrt(np.mean(1.0 / r_i - 1.0 / 10))
    err = (x - clean.mean(axis=0))[~full]
    assert np.sqrt(np.mean(err**2)) <= expected * (1 + 5 / math.sqrt(2 * err.size))
    # A nan-unaware mean would be NaN there; treating NaN as 0 would be off by x/R.
    assert np.max(np.abs(err)) < 0.05 * 3.0 / 10


def test_fill_missing_is_circular_linear_interpolation() -> None:
    x = np.cos(N1 * THETA + 0.3)
    y = x.copy()
    holes = [0, 1, M - 1, 500, 1000, 1001, 1002]
    y[holes] = np.nan
    f = T.fill_missing(y)
    assert np.all(np.isfinite(f))
    np.testing.assert_array_equal(f[np.isfinite(y)], x[np.isfinite(y)])
    # Exactly the straight line between the neighbours, across the wrap-around too:
    # samples M-1, 0, 1 lie between M-2 and 2 (4 steps).
    for i, (a, b, n) in {M - 1: (M - 2, 2, 1), 0: (M - 2, 2, 2), 1: (M - 2, 2, 3)}.items():
        assert f[i] == pytest.approx(x[a] + n / 4 * (x[b] - x[a]), abs=4 * EPS)
    assert f[1001] == pytest.approx(0.5 * (x[999] + x[1003]), abs=4 * EPS)
    # Error bound (g+1)^2 h^2 k^2 A / 8 for a gap of g samples (g = 3 here, k = 44, A = 1).
    h = 2 * np.pi / M
    assert np.max(np.abs(f - x)) <= (3 + 1) ** 2 * h**2 * N1**2 / 8
    assert np.max(np.abs(f - x)) > 0.1 * (3 + 1) ** 2 * h**2 * N1**2 / 8  # not trivial
    assert T.fill_missing(x) is x or np.array_equal(T.fill_missing(x), x)
    with pytest.raises(ValueError):
        T.fill_missing(np.full(8, np.nan))
    with pytest.raises(ValueError):
        T.fill_missing(np.array([1.0, np.inf, np.nan]))


def test_tsa_fills_samples_missing_in_every_revolution() -> None:
    revs = np.tile(_mesh_signal(), (4, 1))
    revs[:, 1234] = np.nan  # finite in no revolution
    revs[2, 2000] = np.nan  # finite in three
    raw = T.tsa(revs, fill=False)
    assert np.isnan(raw[1234]) and np.count_nonzero(np.isnan(raw)) == 1
    x = T.tsa(revs)
    assert x[1234] == pytest.approx(0.5 * (raw[1233] + raw[1235]), abs=8 * EPS)
    np.testing.assert_allclose(x[2000], _mesh_signal()[2000], rtol=0, atol=8 * EPS * 4.65)
    with pytest.raises(ValueError):
        T.tsa(np.array([[1.0, np.inf]]))


def test_accumulator_with_missing_samples() -> None:
    rng = np.random.default_rng(9)
    clean = _mesh_signal() + rng.normal(0.0, 0.01, size=(13, M))
    lossy = _lossy(clean, 0.005, 10)
    lossy[3:13, 77] = np.nan  # the last 10 all miss sample 77
    acc = T.TsaAccumulator(10, M)
    for rev in lossy:
        acc.add(rev)
    held = lossy[3:]
    np.testing.assert_array_equal(acc.revolutions, held)
    np.testing.assert_array_equal(acc.finite_counts, np.isfinite(held).sum(axis=0))
    assert acc.finite_counts[77] == 0
    x = acc.mean
    assert np.all(np.isfinite(x))
    # The ring buffer sums in slot order, not in age order: 10 terms, 10 eps max|x|.
    np.testing.assert_allclose(x, T.tsa(held), rtol=0, atol=10 * EPS * np.nanmax(np.abs(held)))
    # condition metrics and the residual validate finiteness: the filled TSA passes.
    assert all(math.isfinite(v) for v in T.condition_metrics(x, N1).values())
    assert np.all(np.isfinite(T.residual(x, N1)))
    # Once only clean revolutions are held, the plain mean comes back, bit for bit (slot
    # order: 13 adds left the ring at slot 3, so slot i now holds clean[(i - 3) % 10]).
    for rev in clean[:10]:
        acc.add(rev)
    np.testing.assert_array_equal(acc.mean, np.roll(clean[:10], 3, axis=0).mean(axis=0))
    with pytest.raises(ValueError):
        acc.add(np.full(M, np.nan))
    with pytest.raises(ValueError):
        acc.add(np.where(np.arange(M) == 5, np.inf, 0.0))
    assert acc.count == 10


# --- residual / regular / difference ------------------------------------------------------


def test_residual_of_pure_mesh_harmonics_is_zero() -> None:
    r = T.residual(_mesh_signal(), N1)
    # irfft round-off: ~eps * sum of amplitudes * a few log2(M) operations.
    assert np.max(np.abs(r)) < 1e-12


def test_residual_keeps_shaft_order_sine_unchanged() -> None:
    x = 0.7 * np.sin(5 * THETA + 0.2) + 0.1 * np.cos(45 * THETA)  # 45 = first sideband
    np.testing.assert_allclose(T.residual(x, N1), x, rtol=0, atol=1e-13)


def test_residual_dc_option() -> None:
    x = 2.5 + np.cos(N1 * THETA)
    np.testing.assert_allclose(T.residual(x, N1), 2.5, rtol=0, atol=1e-13)
    np.testing.assert_allclose(T.residual(x, N1, remove_dc=True), 0.0, rtol=0, atol=1e-13)
    y = np.cos(THETA) + np.cos(7 * THETA)
    np.testing.assert_allclose(
        T.residual(y, N1, shaft_harmonics=1), np.cos(7 * THETA), rtol=0, atol=1e-13
    )


def test_regular_keeps_mesh_sidebands_and_shaft_order_only() -> None:
    regular_part = (
        1.0
        + 0.3 * np.cos(THETA)
        + 2.0 * np.cos(N1 * THETA)
        + 0.5 * np.cos((N1 - 1) * THETA + 0.4)
        + 0.25 * np.sin((2 * N1 + 1) * THETA)
    )
    other = 0.2 * np.cos(10 * THETA) + 0.1 * np.sin((N1 + 2) * THETA)  # 2nd-order sideband
    x = regular_part + other
    np.testing.assert_allclose(T.regular_signal(x, N1), regular_part, rtol=0, atol=1e-12)
    np.testing.assert_allclose(T.difference_signal(x, N1), other, rtol=0, atol=1e-12)
    # With two sidebands, N1 + 2 becomes regular.
    np.testing.assert_allclose(
        T.difference_signal(x, N1, n_sidebands=2), 0.2 * np.cos(10 * THETA), atol=1e-12
    )


def test_order_amplitudes_convention() -> None:
    x = 3.0 + 2.0 * np.cos(N1 * THETA + 1.0) + 0.5 * np.cos(np.pi * np.arange(M))
    amps = T.order_amplitudes(x, [0, N1, M // 2, 7])
    np.testing.assert_allclose(amps, [3, 2, 0.5, 0], rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        T.order_amplitudes(x, [M])


# --- metrics -------------------------------------------------------------------------------


def test_kurtosis_and_moments_of_sine() -> None:
    x = 1.7 * np.sin(3 * THETA + 0.1)
    # sum cos^4 = 3M/8, cos^6 = 5M/16, cos^8 = 35M/128 exactly for 8k < M.
    assert T.kurtosis(x) == pytest.approx(1.5, rel=1e-12)
    assert T.m6a(x) == pytest.approx(2.5, rel=1e-12)
    assert T.m8a(x) == pytest.approx(35 / 128 * 16, rel=1e-12)


def test_rms_of_sine() -> None:
    a = 0.042
    assert T.rms(a * np.sin(44 * THETA)) == pytest.approx(a / math.sqrt(2), rel=1e-13)


def test_fm4_m6a_m8a_of_gaussian_noise() -> None:
    rng = np.random.default_rng(42)
    n_trials = 20
    vals = np.array(
        [
            [
                T.fm4(d),
                T.m6a(d),
                T.m8a(d),
            ]
            for d in (T.difference_signal(rng.normal(size=M), N1) for _ in range(n_trials))
        ]
    )
    means = vals.mean(axis=0)
    # Gaussian moments 3, 15, 105; the std of the sample kurtosis is sqrt(24/M) = 0.082, of
    # the mean over 20 trials 0.018: 5 sigma = 0.09. M6A, M8A are heavier tailed: looser.
    assert abs(means[0] - 3.0) < 5 * math.sqrt(24 / M / n_trials)
    assert abs(means[1] - 15.0) < 2.0
    assert abs(means[2] - 105.0) < 35.0


def test_fm0_of_pure_mesh_fundamental_is_two() -> None:
    x = 0.8 * np.cos(N1 * THETA + 0.7)
    # PP = 2a; the sampled extremes sit at most half a sample (N1*pi/M rad of mesh phase)
    # from the true ones, so the sampled PP lies in [2a cos(N1 pi / M), 2a].
    assert 2.0 * math.cos(N1 * math.pi / M) <= T.fm0(x, N1) <= 2.0 * (1 + 1e-12)
    # Two harmonics: the amplitude sum is 1.5; compare with the sampled peak-to-peak.
    y = np.cos(N1 * THETA) + 0.5 * np.cos(2 * N1 * THETA)
    assert T.fm0(y, N1) == pytest.approx((y.max() - y.min()) / 1.5, rel=1e-12)
    with pytest.raises(ValueError):
        T.fm0(np.cos(3 * THETA), N1)


def test_na4_history_normalisation() -> None:
    r = 0.3 * np.sin(7 * THETA) + 0.1 * np.cos(50 * THETA)
    k = T.kurtosis(r)
    assert T.na4(r) == pytest.approx(k, rel=1e-13)
    v = T.residual_variance(r)
    # History of variances 3v: mean over (3v, 3v, 3v, v) = 2.5v -> NA4 = k / 2.5^2.
    assert T.na4(r, [3 * v, 3 * v, 3 * v]) == pytest.approx(k / 6.25, rel=1e-12)
    with pytest.raises(ValueError):
        T.na4(r, [np.nan])


def test_condition_metrics_keys_and_consistency() -> None:
    rng = np.random.default_rng(7)
    x = _mesh_signal() + 0.05 * rng.normal(size=M)
    m = T.condition_metrics(x, N1)
    assert tuple(m) == T.METRIC_KEYS
    d = T.difference_signal(x, N1)
    assert m["fm4"] == T.fm4(d)
    assert m["na4"] == T.kurtosis(T.residual(x, N1))
    assert m["rms"] == T.rms(x)
    assert m["fm0"] == T.fm0(x, N1)
    # A localised bump on top of the mesh signal raises FM4 well above the Gaussian 3.
    bump = np.where(np.abs(THETA - 2.0) < 0.02, 1.0, 0.0)
    assert T.condition_metrics(x + bump, N1)["fm4"] > 10.0


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_condition_metrics_share_one_spectrum_and_equal_the_metrics_one_by_one(seed) -> None:
    # condition_metrics transforms the TSA once for the regular signal, the residual and
    # FM0: bit for bit the public functions, each of which transforms it itself.
    rng = np.random.default_rng(seed)
    x = _mesh_signal() + 0.05 * rng.normal(size=M) + np.where(
        np.abs(THETA - rng.uniform(0, 6)) < 0.03, 0.3, 0.0)
    history = rng.uniform(0.5, 2.0, 5) * float(np.var(T.residual(x, N1)))
    for kw in ({}, {'n_harmonics': 20, 'n_sidebands': 2, 'shaft_harmonics': 3}):
        m = T.condition_metrics(x, N1, history, **kw)
        h = kw.get('n_harmonics', 40)
        d = T.difference_signal(x, N1, h, kw.get('n_sidebands', 1), kw.get('shaft_harmonics', 1))
        want = {'fm0': T.fm0(x, N1, h), 'fm4': T.fm4(d),
                'na4': T.na4(T.residual(x, N1, h), history), 'm6a': T.m6a(d),
                'm8a': T.m8a(d), 'kurtosis': T.kurtosis(x), 'rms': T.rms(x)}
        assert m == want
