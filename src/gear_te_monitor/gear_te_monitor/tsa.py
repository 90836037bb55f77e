"""Time-synchronous average, residual / regular / difference signals and gear metrics.

This module implements model.md s. 6 (TSA and the residual of paper Fig. 7) and the standard
gear condition metrics FM0, FM4, NA4, M6A, M8A, kurtosis and RMS as MATLAB's
``gearConditionMetrics`` (Predictive Maintenance Toolbox) defines them after Lebold et al.
(2000), "Review of vibration analysis methods for gearbox diagnostics and prognostics".

All signals are one pinion revolution sampled uniformly in pinion angle (M samples, normally
3600 at 0.1 deg). Frequencies are therefore *shaft orders*: rfft bin k is order k (k cycles
per pinion revolution) and the mesh orders are k = N1*m. Values keep the unit of the input
(m/s for TE speed); every metric is dimensionless except RMS. The module imports no ROS code.

Exact signal definitions used here (orders are rfft bins of the M-sample revolution):

* residual (paper Fig. 7, model.md s. 6): the TSA with the mesh orders N1*m, m = 1..H,
  set to zero; optionally also DC and the first S shaft orders (Lebold's variant).
* regular: the TSA restricted to DC, the shaft orders 1..S and, for m = 1..H, the mesh order
  N1*m with its sidebands N1*m +- 1..B (B = 1: "mesh harmonics and their first-order
  sidebands", the definition behind MATLAB's ``tsaregular``/``tsadifference``).
* difference: TSA - regular.

Missing samples: TE-speed revolutions may carry NaN samples (lost or bad encoder pulses, see
``gear_te_monitor.te``). The TSA averages each sample over the revolutions where it is finite;
a sample finite in no revolution is filled by circular linear interpolation in angle
(:func:`fill_missing`), so the TSA handed to the metrics is always finite. Every other
function here takes finite signals only and raises ValueError otherwise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Keys of the dictionary returned by :func:`condition_metrics`.
METRIC_KEYS: tuple[str, ...] = ("fm0", "fm4", "na4", "m6a", "m8a", "kurtosis", "rms")


def _revolution(x: ArrayLike) -> NDArray[np.float64]:
    """Validate one revolution: a finite 1-D float array of at least four samples."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1 or arr.size < 4:
        raise ValueError("expected a 1-D signal of at least 4 samples (one revolution)")
    if not np.all(np.isfinite(arr)):
        raise ValueError("signal contains non-finite values")
    return arr


def _check_orders(n_teeth: int, n_harmonics: int) -> None:
    if n_teeth < 1:
        raise ValueError("n_teeth must be >= 1")
    if n_harmonics < 0:
        raise ValueError("n_harmonics must be >= 0")


def fill_missing(x: ArrayLike) -> NDArray[np.float64]:
    """Fill NaN samples of one revolution by circular linear interpolation in angle.

    A NaN sample i is replaced by the straight line between the nearest finite samples
    before and after it, the revolution being periodic (the last sample neighbours the
    first). For a gap of g samples of width h = 2*pi/M rad the error is at most
    (g+1)^2 h^2 / 8 * max|d^2x/dtheta^2|; for a shaft-order-k component of amplitude A that
    is (g+1)^2 h^2 k^2 A / 8, e.g. 0.03 % of A for one sample at the mesh order k = 44.

    Args:
        x: One revolution (M,) sampled uniformly in angle; NaN marks missing samples.

    Returns:
        A copy of x with the NaN samples filled (x itself when nothing is missing).

    Raises:
        ValueError: If x is not 1-D, has an infinite value, or has no finite sample.
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1 or arr.size < 1:
        raise ValueError("expected a non-empty 1-D signal")
    missing = np.isnan(arr)
    if not missing.any():
        if not np.all(np.isfinite(arr)):
            raise ValueError("signal contains infinite values")
        return arr
    if np.isinf(arr).any():
        raise ValueError("signal contains infinite values")
    known = np.flatnonzero(~missing)
    if known.size == 0:
        raise ValueError("signal has no finite sample to fill from")
    out = arr.copy()
    gaps = np.flatnonzero(missing)
    out[gaps] = np.interp(gaps, known, arr[known], period=arr.size)
    return out


def _nan_mean(arr: NDArray[np.float64], fill: bool) -> NDArray[np.float64]:
    """Per-sample mean over the finite entries of (R, M) arr (no infinities in arr).

    Summation order is that of ``arr.mean(axis=0)`` (rows in order, zeros in place of NaN),
    so a sample finite in every revolution gets exactly the plain mean's bits.
    """
    finite = ~np.isnan(arr)
    counts = np.count_nonzero(finite, axis=0)
    with np.errstate(invalid="ignore"):
        mean = np.where(finite, arr, 0.0).sum(axis=0) / counts
    return fill_missing(mean) if fill else mean


def tsa(revolutions: ArrayLike, fill: bool = True) -> NDArray[np.float64]:
    """Time-synchronous average over revolutions (model.md s. 6; paper Fig. 6).

    x(theta_i) = (1/R_i) sum of the R_i revolutions whose sample i is finite (a nan-aware
    mean: missing TE-speed samples are NaN). With nothing missing, R_i = R and this is the
    plain mean. A sample finite in no revolution (R_i = 0) is filled by
    :func:`fill_missing` unless ``fill`` is False.

    Args:
        revolutions: Array (R, M) of R revolutions, each sampled at the same M pinion
            angles (for TE speed: m/s at angles (k + 1/2) * 2*pi/M rad); NaN = missing.
        fill: Fill samples finite in no revolution (otherwise they stay NaN).

    Returns:
        The TSA, shape (M,), same unit as the input; finite when ``fill``. Zero-mean noise
        of rms sigma that is independent between revolutions leaves sigma / sqrt(R_i).

    Raises:
        ValueError: If the input is not a non-empty 2-D array, has an infinite value, or
            (with ``fill``) has no finite value at all.
    """
    arr = np.asarray(revolutions, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError("tsa expects an array of shape (R, M) with R >= 1")
    if np.all(np.isfinite(arr)):
        return arr.mean(axis=0)
    if np.isinf(arr).any():
        raise ValueError("tsa input contains infinite values")
    return _nan_mean(arr, fill)


class TsaAccumulator:
    """Ring buffer of the last N complete revolutions and their TSA (model.md s. 6).

    The mean is recomputed from the stored revolutions on every read, so it carries no
    running-sum rounding drift however long the stream runs. Revolutions may have missing
    (NaN) samples; :attr:`mean` is then the nan-aware TSA of :func:`tsa` (filled, finite).

    Args:
        n_revolutions: Number N of revolutions averaged (the paper uses 10).
        n_samples: Samples per revolution M; taken from the first revolution when None.
    """

    def __init__(self, n_revolutions: int, n_samples: int | None = None) -> None:
        if n_revolutions < 1:
            raise ValueError("n_revolutions must be >= 1")
        if n_samples is not None and n_samples < 1:
            raise ValueError("n_samples must be >= 1")
        self._capacity = int(n_revolutions)
        self._n_samples = n_samples
        self._buffer: NDArray[np.float64] | None = None
        self._has_nan = np.zeros(self._capacity, dtype=bool)
        self._next = 0
        self._count = 0

    @property
    def capacity(self) -> int:
        """Number N of revolutions averaged when the buffer is full."""
        return self._capacity

    @property
    def count(self) -> int:
        """Number of revolutions currently held (0..N)."""
        return self._count

    @property
    def is_full(self) -> bool:
        """True once N revolutions have been added since construction or reset()."""
        return self._count == self._capacity

    def reset(self) -> None:
        """Forget every stored revolution (the sample count M is kept if it was fixed)."""
        self._next = 0
        self._count = 0
        self._has_nan[:] = False

    def add(self, revolution: ArrayLike) -> None:
        """Add one complete revolution, replacing the oldest when the buffer is full.

        Args:
            revolution: Array (M,) of one revolution on the common angle grid; NaN marks a
                missing sample.

        Raises:
            ValueError: If the revolution is not 1-D, has an infinite value or no finite
                sample, or its length differs from M.
        """
        rev = np.asarray(revolution, dtype=np.float64)
        if rev.ndim != 1 or rev.size < 1:
            raise ValueError("a revolution must be a non-empty 1-D array")
        has_nan = False
        if not np.all(np.isfinite(rev)):
            if np.isinf(rev).any():
                raise ValueError("revolution contains infinite values")
            if np.isnan(rev).all():
                raise ValueError("revolution has no finite sample")
            has_nan = True
        if self._n_samples is None:
            self._n_samples = rev.size
        if rev.size != self._n_samples:
            raise ValueError(f"revolution has {rev.size} samples, expected {self._n_samples}")
        if self._buffer is None or self._buffer.shape[1] != self._n_samples:
            self._buffer = np.empty((self._capacity, self._n_samples), dtype=np.float64)
        self._buffer[self._next] = rev
        self._has_nan[self._next] = has_nan
        self._next = (self._next + 1) % self._capacity
        self._count = min(self._count + 1, self._capacity)

    @property
    def revolutions(self) -> NDArray[np.float64]:
        """Copy of the stored revolutions, oldest first, shape (count, M) (NaN = missing)."""
        if self._buffer is None or self._count == 0:
            return np.empty((0, self._n_samples or 0), dtype=np.float64)
        if self._count < self._capacity:
            return self._buffer[: self._count].copy()
        return np.roll(self._buffer, -self._next, axis=0)

    @property
    def finite_counts(self) -> NDArray[np.int64]:
        """Per sample, the number R_i of stored revolutions in which it is finite, (M,)."""
        if self._buffer is None or self._count == 0:
            return np.zeros(self._n_samples or 0, dtype=np.int64)
        held = self._buffer[: self._count]
        return np.count_nonzero(~np.isnan(held), axis=0).astype(np.int64)

    @property
    def mean(self) -> NDArray[np.float64]:
        """TSA of the stored revolutions, shape (M,), always finite.

        Each sample is averaged over the stored revolutions where it is finite; one finite
        in none of them is filled by :func:`fill_missing` (circular linear interpolation).

        Raises:
            ValueError: If no revolution has been added.
        """
        if self._buffer is None or self._count == 0:
            raise ValueError("TsaAccumulator holds no revolution")
        held = self._buffer[: self._count]
        if not self._has_nan[: self._count].any():
            return held.mean(axis=0)
        return _nan_mean(held, fill=True)


def mesh_orders(n_samples: int, n_teeth: int, n_harmonics: int = 40) -> NDArray[np.int64]:
    """Mesh orders N1*m, m = 1..n_harmonics, that lie at or below the Nyquist order M/2.

    Args:
        n_samples: Samples per revolution M.
        n_teeth: Teeth N1 of the averaged (pinion) shaft.
        n_harmonics: Number H of mesh harmonics.

    Returns:
        The rfft bin indices of the mesh harmonics, ascending.
    """
    _check_orders(n_teeth, n_harmonics)
    orders = n_teeth * np.arange(1, n_harmonics + 1, dtype=np.int64)
    return orders[orders <= n_samples // 2]


def _regular_orders(
    n_samples: int, n_teeth: int, n_harmonics: int, n_sidebands: int, shaft_harmonics: int
) -> NDArray[np.int64]:
    """Bins kept by the regular signal: DC, shaft orders 1..S, mesh orders +- B sidebands."""
    if n_sidebands < 0 or shaft_harmonics < 0:
        raise ValueError("n_sidebands and shaft_harmonics must be >= 0")
    mesh = mesh_orders(n_samples, n_teeth, n_harmonics)
    offsets = np.arange(-n_sidebands, n_sidebands + 1, dtype=np.int64)
    bands = (mesh[:, None] + offsets[None, :]).ravel()
    shaft = np.arange(0, shaft_harmonics + 1, dtype=np.int64)
    kept = np.unique(np.concatenate((shaft, bands)))
    return kept[(kept >= 0) & (kept <= n_samples // 2)]


def residual(
    x: ArrayLike,
    n_teeth: int,
    n_harmonics: int = 40,
    remove_dc: bool = False,
    shaft_harmonics: int = 0,
) -> NDArray[np.float64]:
    """Residual signal: the TSA with the mesh harmonics removed (paper Fig. 7; model.md s. 6).

    X = rfft(x); X[N1*m] = 0 for m = 1..H (and X[0] if remove_dc, and X[1..S] if
    shaft_harmonics = S > 0, Lebold's variant); r = irfft(X, M). A signal made only of mesh
    harmonics therefore has a zero residual, and any other order passes unchanged.

    Args:
        x: One revolution (M,), e.g. the TSA of TE speed in m/s.
        n_teeth: Teeth N1 of the pinion (44 on the paper's rig).
        n_harmonics: Number H of mesh harmonics removed (40: orders up to 1760 < M/2).
        remove_dc: Also remove the mean (order 0).
        shaft_harmonics: Also remove shaft orders 1..S (0: the paper's definition).

    Returns:
        The residual signal (M,), same unit as x.
    """
    arr = _revolution(x)
    return _residual_of(np.fft.rfft(arr), arr.size, n_teeth, n_harmonics, remove_dc,
                        shaft_harmonics)


def _residual_of(spec: NDArray[np.complex128], n: int, n_teeth: int, n_harmonics: int,
                 remove_dc: bool = False, shaft_harmonics: int = 0) -> NDArray[np.float64]:
    """:func:`residual` from the revolution's rfft ``spec`` of ``n`` samples (not modified)."""
    spec = spec.copy()
    spec[mesh_orders(n, n_teeth, n_harmonics)] = 0.0
    if remove_dc:
        spec[0] = 0.0
    if shaft_harmonics < 0:
        raise ValueError("shaft_harmonics must be >= 0")
    spec[1 : shaft_harmonics + 1] = 0.0
    return np.fft.irfft(spec, n=n)


def regular_signal(
    x: ArrayLike,
    n_teeth: int,
    n_harmonics: int = 40,
    n_sidebands: int = 1,
    shaft_harmonics: int = 1,
) -> NDArray[np.float64]:
    """Regular signal: DC, shaft orders and mesh harmonics with their sidebands.

    Kept rfft bins: 0; 1..S; N1*m + s for m = 1..H and s = -B..B. Every other bin is set to
    zero. With B = 1 this is "the gear mesh harmonics and their first-order sidebands" plus
    the shaft order(s) (Lebold 2000; MATLAB ``tsaregular`` / ``tsadifference`` with one
    sideband).

    Args:
        x: One revolution (M,).
        n_teeth: Teeth N1 of the pinion.
        n_harmonics: Number H of mesh harmonics kept.
        n_sidebands: Sideband order B kept around each mesh harmonic.
        shaft_harmonics: Shaft orders 1..S kept.

    Returns:
        The regular signal (M,), same unit as x.
    """
    arr = _revolution(x)
    return _regular_of(np.fft.rfft(arr), arr.size, n_teeth, n_harmonics, n_sidebands,
                       shaft_harmonics)


def _regular_of(spec: NDArray[np.complex128], n: int, n_teeth: int, n_harmonics: int,
                n_sidebands: int, shaft_harmonics: int) -> NDArray[np.float64]:
    """:func:`regular_signal` from the rfft ``spec`` of ``n`` samples (not modified)."""
    spec = spec.copy()
    kept = np.zeros(spec.size, dtype=bool)
    kept[_regular_orders(n, n_teeth, n_harmonics, n_sidebands, shaft_harmonics)] = True
    spec[~kept] = 0.0
    return np.fft.irfft(spec, n=n)


def difference_signal(
    x: ArrayLike,
    n_teeth: int,
    n_harmonics: int = 40,
    n_sidebands: int = 1,
    shaft_harmonics: int = 1,
) -> NDArray[np.float64]:
    """Difference signal d = x - regular_signal(x) (Lebold 2000; MATLAB ``tsadifference``).

    Args:
        x: One revolution (M,).
        n_teeth: Teeth N1 of the pinion.
        n_harmonics: Number H of mesh harmonics removed.
        n_sidebands: Sideband order B removed around each mesh harmonic.
        shaft_harmonics: Shaft orders 1..S removed.

    Returns:
        The difference signal (M,), zero mean, same unit as x.
    """
    arr = _revolution(x)
    return arr - regular_signal(arr, n_teeth, n_harmonics, n_sidebands, shaft_harmonics)


def order_amplitudes(x: ArrayLike, orders: ArrayLike) -> NDArray[np.float64]:
    """Single-sided amplitudes of the given shaft orders of one revolution.

    A component a*cos(k*theta + phi) with 0 < k < M/2 has amplitude a; order 0 and the
    Nyquist order M/2 are not doubled.

    Args:
        x: One revolution (M,).
        orders: Integer orders in 0..M/2.

    Returns:
        Amplitudes in the unit of x, one per order.
    """
    arr = _revolution(x)
    k = np.asarray(orders, dtype=np.int64)
    if np.any(k < 0) or np.any(k > arr.size // 2):
        raise ValueError("orders must lie in 0..M/2")
    return _amplitudes_of(np.fft.rfft(arr), arr.size, k)


def _amplitudes_of(spec: NDArray[np.complex128], n: int, k: NDArray[np.int64]
                   ) -> NDArray[np.float64]:
    """:func:`order_amplitudes` at orders ``k`` from the rfft ``spec`` of ``n`` samples."""
    scale = np.where((k == 0) | (2 * k == n), 1.0, 2.0) / n
    return np.abs(spec[k]) * scale


def _standardised_moment(x: NDArray[np.float64], order: int, variance: float) -> float:
    """mean((x - mean x)**order) / variance**(order/2), the Lebold normalised moment."""
    return _standardised_moments(x, (order,), variance)[0]


def _standardised_moments(x: NDArray[np.float64], orders: tuple[int, ...],
                          variance: float) -> list[float]:
    """:func:`_standardised_moment` of each order, the deviation and its powers made once."""
    dev = x - x.mean()
    if not variance > 0.0:
        raise ValueError("signal has zero variance; the normalised moment is undefined")
    # Integer powers by repeated products: numpy's float power is ~10x slower.
    d2 = dev * dev
    powers = {2: d2, 4: d2 * d2} if any(o >= 4 for o in orders) else {2: d2}
    out = []
    for order in orders:
        if order not in powers:
            powers[order] = (d2 * dev if order == 3 else powers[4] * powers[4] if order == 8
                             else powers[4] * d2 if order == 6 else dev**order)
        out.append(float(np.mean(powers[order]) / variance ** (order / 2)))
    return out


def kurtosis(x: ArrayLike) -> float:
    """Kurtosis N*sum((x-mean)^4) / (sum((x-mean)^2))^2 (not excess: Gaussian = 3, sine = 1.5).

    Args:
        x: Signal samples.

    Returns:
        The (Pearson) kurtosis, dimensionless.
    """
    arr = _revolution(x)
    return _standardised_moment(arr, 4, float(np.var(arr)))


def rms(x: ArrayLike) -> float:
    """Root mean square sqrt(mean(x^2)), mean not removed (unit of x; sine: A/sqrt(2)).

    Args:
        x: Signal samples.

    Returns:
        The RMS in the unit of x.
    """
    arr = _revolution(x)
    return float(np.sqrt(np.mean(arr * arr)))


def fm0(x: ArrayLike, n_teeth: int, n_harmonics: int = 40) -> float:
    """FM0 = peak-to-peak of the TSA / sum of the mesh-harmonic amplitudes (Lebold 2000).

    FM0 = (max x - min x) / sum_{m=1..H} P_m, with P_m the single-sided amplitude of mesh
    order N1*m of the TSA (equal to that of the regular signal). A pure mesh fundamental
    a*cos(N1*theta) gives FM0 = 2a/a = 2.

    Args:
        x: TSA (M,).
        n_teeth: Teeth N1 of the pinion.
        n_harmonics: Number H of mesh harmonics summed.

    Returns:
        FM0, dimensionless.
    """
    arr = _revolution(x)
    return _fm0_of(arr, np.fft.rfft(arr), n_teeth, n_harmonics)


def _fm0_of(arr: NDArray[np.float64], spec: NDArray[np.complex128], n_teeth: int,
            n_harmonics: int) -> float:
    """:func:`fm0` of the revolution ``arr`` with its rfft ``spec``."""
    amps = _amplitudes_of(spec, arr.size, mesh_orders(arr.size, n_teeth, n_harmonics))
    total = float(np.sum(amps))
    # Below the FFT round-off floor (~eps * M * max|x|) there is no mesh content at all.
    if not total > np.finfo(float).eps * arr.size * float(np.max(np.abs(arr))):
        raise ValueError("no mesh-harmonic content: FM0 is undefined")
    return float((arr.max() - arr.min()) / total)


def fm4(d: ArrayLike) -> float:
    """FM4 = N*sum((d-mean)^4) / (sum((d-mean)^2))^2 of the difference signal (Lebold 2000).

    Args:
        d: Difference signal (M,); see :func:`difference_signal`.

    Returns:
        FM4, dimensionless (3 for Gaussian d, 1.5 for a sine).
    """
    return kurtosis(d)


def m6a(d: ArrayLike) -> float:
    """M6A = N^2*sum((d-mean)^6) / (sum((d-mean)^2))^3 of the difference signal.

    Args:
        d: Difference signal (M,).

    Returns:
        M6A, dimensionless (15 for Gaussian d, 2.5 for a sine).
    """
    arr = _revolution(d)
    return _standardised_moment(arr, 6, float(np.var(arr)))


def m8a(d: ArrayLike) -> float:
    """M8A = N^3*sum((d-mean)^8) / (sum((d-mean)^2))^4 of the difference signal.

    Args:
        d: Difference signal (M,).

    Returns:
        M8A, dimensionless (105 for Gaussian d, 4.375 for a sine).
    """
    arr = _revolution(d)
    return _standardised_moment(arr, 8, float(np.var(arr)))


def residual_variance(r: ArrayLike) -> float:
    """Population variance (1/N)*sum((r-mean)^2) of a residual signal, as NA4 averages it.

    Args:
        r: Residual signal (M,).

    Returns:
        The variance in the squared unit of r.
    """
    return float(np.var(_revolution(r)))


def na4(r: ArrayLike, previous_variances: ArrayLike | None = None) -> float:
    """NA4: kurtosis of the residual normalised by the run's average residual variance.

    NA4_j = N*sum_i (r_ij - mean r_j)^4 / [(1/j) * sum_{l=1..j} sum_i (r_il - mean r_l)^2]^2
    (Lebold 2000; MATLAB ``gearConditionMetrics`` averages over the records up to and
    including the current one). With no history it equals the kurtosis of r.

    Args:
        r: Residual signal of the current record (M,); see :func:`residual`.
        previous_variances: Variances (see :func:`residual_variance`) of the residuals of the
            earlier records of the run, oldest first; None or empty for a single record.

    Returns:
        NA4, dimensionless.
    """
    arr = _revolution(r)
    current = float(np.var(arr))
    history = np.asarray([] if previous_variances is None else previous_variances, float)
    if history.ndim != 1 or not np.all(np.isfinite(history)) or np.any(history < 0.0):
        raise ValueError("previous_variances must be a 1-D array of finite variances >= 0")
    mean_variance = float((history.sum() + current) / (history.size + 1))
    return _standardised_moment(arr, 4, mean_variance)


def condition_metrics(
    x: ArrayLike,
    n_teeth: int,
    previous_residual_variances: ArrayLike | None = None,
    n_harmonics: int = 40,
    n_sidebands: int = 1,
    shaft_harmonics: int = 1,
) -> dict[str, float]:
    """Gear condition metrics of one TSA, as MATLAB's ``gearConditionMetrics`` defines them.

    * fm0: :func:`fm0` of the TSA x.
    * fm4, m6a, m8a: normalised 4th/6th/8th moments of the difference signal
      (:func:`difference_signal` with n_harmonics, n_sidebands, shaft_harmonics).
    * na4: :func:`na4` of the residual (:func:`residual`, mesh harmonics removed, the
      paper's Fig. 7 definition) against the run's history of residual variances.
    * kurtosis, rms: of the TSA x.

    Args:
        x: TSA of one revolution (M,), e.g. TE speed in m/s.
        n_teeth: Teeth N1 of the pinion.
        previous_residual_variances: Residual variances of earlier TSAs of the run, for NA4.
        n_harmonics: Mesh harmonics H used by every signal.
        n_sidebands: Sideband order B of the regular signal.
        shaft_harmonics: Shaft orders 1..S of the regular signal.

    Returns:
        Dictionary with the keys of :data:`METRIC_KEYS`; rms has the unit of x, the rest are
        dimensionless.
    """
    arr = _revolution(x)
    spec = np.fft.rfft(arr)  # once: the regular signal, the residual and FM0 share it
    d = arr - _regular_of(spec, arr.size, n_teeth, n_harmonics, n_sidebands, shaft_harmonics)
    r = _residual_of(spec, arr.size, n_teeth, n_harmonics)
    fm0 = _fm0_of(arr, spec, n_teeth, n_harmonics)
    # fm4, m6a, m8a of d (:func:`fm4`, :func:`m6a`, :func:`m8a`): one deviation, one variance
    d4, d6, d8 = _standardised_moments(_revolution(d), (4, 6, 8), float(np.var(d)))
    return {
        "fm0": fm0,
        "fm4": d4,
        "na4": na4(r, previous_residual_variances),
        "m6a": d6,
        "m8a": d8,
        "kurtosis": kurtosis(arr),
        "rms": rms(arr),
    }


def band_limit(x: ArrayLike, max_order: int) -> NDArray[np.float64]:
    """Keep shaft orders 0..max_order of one revolution (an ideal low-pass in the order domain).

    Counter quantisation noise of the TE speed is white in order, while the gear signal of
    the TSA lies in the first few mesh harmonics (for the Table 1 rig 99 % of its energy is
    below order 88 = 2 N1). The monitor computes its indicators and moving average on the TSA
    limited to ``max_order`` (default 4 N1), in the live chain and in the simulated curves
    alike; this is beyond the paper, whose encoders' noise level is not given.

    Args:
        x: One revolution (M samples).
        max_order: Highest shaft order kept; ``0`` or >= M/2 returns ``x`` unchanged.

    Returns:
        The band-limited revolution (M samples, same unit).
    """
    arr = _revolution(x)
    if max_order <= 0 or max_order >= arr.size // 2:
        return arr.copy()
    spec = np.fft.rfft(arr)
    spec[max_order + 1:] = 0.0
    return np.fft.irfft(spec, arr.size)
