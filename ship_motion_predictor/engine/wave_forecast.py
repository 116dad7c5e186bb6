"""Kalman extrapolation of the probe wave elevation: the forecast half of Kaplan's "hybrid".

AR(p) on the coarse step Delta = d dt (defaults p = 44, d = 4: 0.4 s on the 10 Hz grid, a
17.6 s span), fitted by multi-segment Burg over the d decimation phases of the last
``fit_window_s`` (:func:`burg_segments`, :func:`fit_ar_model`); companion-form state
x = [eta_t, eta_{t-Delta}, ..., eta_{t-(p-1)Delta}] (m), one Kalman filter per phase
(:class:`PhaseFilter`: ``filterpy``'s predict/update, the same numpy operations without its
bookkeeping); forecast eta_hat(t + m dt) = G[m-1] @ x and its error covariance, interpolated from
the coarse leads to the fine ones (:func:`build_state_space`).  With ``defer_refits`` the
periodic refits are the caller's (the engine's background jobs, :meth:`~KalmanWaveForecaster.
install`); the first fit after a reset is always done in :meth:`~KalmanWaveForecaster.step`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .phase_filter import PhaseFilter, companion_congruence


@dataclass
class WaveForecastConfig:
    """Settings of :class:`KalmanWaveForecaster` (times in s, lengths in m)."""

    order: int = 44  #: AR order p, in coarse steps (44 x 0.4 s = 17.6 s span; fit needs 36 s)
    decimation: int = 4  #: coarse model step = decimation * grid step (0.4 s at 10 Hz)
    fit_window_s: float = 600.0  #: history used by each Burg fit
    min_fit_s: float = 36.0  #: history needed before the first fit
    refit_interval_s: float = 20.0  #: time between refits
    horizon_s: float = 12.0  #: T_w, how far eta is extrapolated
    measurement_noise_m: float | None = None  #: probe noise std; None = spectrum-floor estimate
    noise_band_hz: float = 3.0  #: spectrum above this frequency is taken as noise (estimate)

    def __post_init__(self):
        if self.order < 1 or self.decimation < 1:
            raise ValueError("order and decimation must be >= 1")
        if self.horizon_s < 0 or self.refit_interval_s <= 0 or self.fit_window_s <= 0:
            raise ValueError("horizon must be >= 0 s, fit window and refit interval > 0 s")


def burg(x, order: int) -> tuple[np.ndarray, float]:
    """Burg AR fit: returns ``(a, q)`` with x_t = sum_i a[i-1] x_{t-i} + e_t, Var(e) = q (m^2)."""
    return burg_segments([x], order)


def burg_segments(segments, order: int) -> tuple[np.ndarray, float]:
    """Burg AR fit pooled over several records of one process (multi-segment Burg).

    Each reflection coefficient minimises the forward + backward error energy summed over
    all segments.  Used on the d phases of a decimated record (x[o::d], o = 0..d-1), so the
    fit uses every grid sample and does not depend on which phase the newest sample is in
    (with an up-sampled input, e.g. a 2.5 Hz sensor on a 10 Hz grid, the phases differ:
    some are raw samples, others interpolated ones).
    """
    segs = [np.asarray(x, dtype=float) for x in segments]
    segs = [x for x in segs if x.size > order]
    if not segs:
        raise ValueError(f"Burg fit of order {order} needs more than {order} samples")
    fs = [x.copy() for x in segs]
    bs = [x.copy() for x in segs]
    a = np.zeros(0)  # prediction-error filter 1 + sum c_i z^-i
    e = float(sum(np.dot(x, x) for x in segs) / sum(x.size for x in segs))
    for m in range(order):
        num = den = 0.0
        for f, b in zip(fs, bs):
            ff, bb = f[m + 1:], b[m:-1]
            num += np.dot(ff, bb)
            den += np.dot(ff, ff) + np.dot(bb, bb)
        k = -2.0 * num / den if den > 0 else 0.0
        a = np.concatenate([a + k * a[::-1], [k]])
        for f, b in zip(fs, bs):
            ff, bb = f[m + 1:], b[m:-1]
            f_new = ff + k * bb
            b[m + 1:] = bb + k * ff
            f[m + 1:] = f_new
        e *= 1.0 - k * k
    return -a, max(e, 0.0)


def noise_floor_variance(x, dt: float, band_hz: float) -> float:
    """White-noise variance (m^2) from the mean periodogram level above ``band_hz``.

    For white noise of variance s^2 the one-sided periodogram |X_k|^2 / n is flat at s^2.
    Returns 0 when the band is above the Nyquist frequency or the record is too short.
    """
    x = np.asarray(x, dtype=float)
    if x.size < 16 or band_hz >= 0.5 / dt:
        return 0.0
    spec = np.abs(np.fft.rfft(x - x.mean())) ** 2 / x.size
    freq = np.fft.rfftfreq(x.size, dt)
    sel = freq > band_hz
    sel[-1] = False  # the Nyquist bin is not doubled
    return float(spec[sel].mean()) if sel.any() else 0.0


def autocovariance(x, max_lag: int) -> np.ndarray:
    """Biased sample autocovariance r[0..max_lag] (m^2) by FFT (positive semi-definite)."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean()
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    s = np.abs(np.fft.rfft(x, nfft)) ** 2
    r = np.fft.irfft(s, nfft)[: max_lag + 1] / n
    if r.size < max_lag + 1:
        r = np.concatenate([r, np.zeros(max_lag + 1 - r.size)])
    return r


def _lagrange_rows(u: np.ndarray, lead_lo: int, n_leads: int) -> np.ndarray:
    """Rows interpolating coarse leads lead_lo..lead_lo+n_leads-1 at positions u (4-point)."""
    u = np.asarray(u, dtype=float)
    l0 = np.floor(u + 1e-12).astype(int)
    frac = u - l0
    J = np.zeros((u.size, n_leads))
    rows = np.arange(u.size)
    exact = np.abs(frac) < 1e-12
    J[rows[exact], l0[exact] - lead_lo] = 1.0
    r, f, b = rows[~exact], frac[~exact], l0[~exact]
    offsets = np.array([-1, 0, 1, 2])
    for _i, oi in enumerate(offsets):
        w = np.ones(f.size)
        for oj in offsets:
            if oj != oi:
                w *= (f - oj) / (oi - oj)
        J[r, b + oi - lead_lo] = w
    return J


@dataclass
class ARStateSpace:
    """Companion-form AR model on the coarse step, with its forecast matrices on the fine grid."""

    a: np.ndarray  #: AR coefficients (p,)
    q: float  #: innovation variance, m^2
    r: float  #: measurement noise variance, m^2
    F: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    gain: np.ndarray  #: (n_fine, p): eta_hat(t + m dt) = gain[m-1] @ x
    error_cov: np.ndarray  #: (n_cov, n_cov) forecast-error covariance of fine leads 1..n_cov
    p0: np.ndarray  #: steady-state posterior state covariance
    error_scale: float = 1.0  #: factor on error_cov for a fitted model (:func:`fpe_factor`)


def fpe_factor(n_samples: int, order: int) -> float:
    """Akaike's final prediction error factor (N + p + 1) / (N - p - 1) (dimensionless).

    The out-of-sample one-step error variance of an AR(p) fitted on N samples over the
    in-sample innovation variance; 3.0 for the first fit (N = 2p + 2 coarse samples per
    phase), 1.06 for the full 600-s window.  The phases of the decimated record are 0.1 s
    apart, so N counts the samples of one phase.
    """
    n, p = int(n_samples), int(order)
    if n <= p + 1:
        raise ValueError(f"AR({p}) needs more than {p + 1} samples for its error, got {n}")
    return (n + p + 1) / (n - p - 1)


def build_state_space(a, q: float, r: float, decimation: int, n_fine: int,
                      n_cov: int, error_scale: float = 1.0) -> ARStateSpace:
    """Companion matrices, fine-grid forecast gain and error covariance for AR(a, q).

    ``error_scale`` multiplies the forecast-error covariance only (the filters keep q): the
    estimation error of a fitted model (:func:`fpe_factor`)."""
    a = np.asarray(a, dtype=float)
    p = a.size
    d = decimation
    F = np.zeros((p, p))
    F[0] = a
    F[1:, :-1] = np.eye(p - 1)
    Q = np.zeros((p, p))
    Q[0, 0] = q
    H = np.zeros((1, p))
    H[0, 0] = 1.0
    n_all = max(n_fine, n_cov, 1)
    top = n_all // d + 2  # highest coarse lead the interpolation touches
    leads = np.arange(-1, top + 1)
    A = np.zeros((leads.size, p))
    A[0, 1 if p > 1 else 0] = 1.0  # lead -1 (state element 1; p = 1 has none, unused weight 0)
    A[1, 0] = 1.0  # lead 0
    row = A[1].copy()
    for i in range(2, leads.size):
        row = row @ F
        A[i] = row
    # AR impulse response psi_j (psi_0 = 1): coarse error = sum_k psi_{l-k} e_k
    psi = A[1:, 0].copy()  # H F^l e1 = (F^l)[0, 0] = row_l[0]
    n_pos = top
    Psi = np.zeros((leads.size, n_pos))
    for i, lead in enumerate(leads):
        if lead > 0:
            Psi[i, :lead] = psi[lead - 1::-1][:lead]
    # steady-state posterior covariance by Riccati iteration (rank-one update, H = e1')
    P = np.eye(p) * max(r, 1e-12 * max(q, 1e-12))
    scale = max(q, r, 1e-300)
    F2 = np.ascontiguousarray(F[:2])
    for it in range(20 * p):
        Pp = companion_congruence(F2, P) if p >= 2 else F @ P @ F.T
        Pp[0, 0] += q
        s = Pp[0, 0] + r
        if s <= 0:
            P = np.zeros((p, p))
            break
        Pn = Pp - np.outer(Pp[:, 0] / s, Pp[0])
        done = it % 8 == 7 and np.max(np.abs(Pn - P)) <= 1e-10 * scale
        P = Pn
        if done:
            break
    P = 0.5 * (P + P.T)
    cov_c = A @ P @ A.T + q * Psi @ Psi.T
    u = np.arange(1, n_all + 1) / d
    J = _lagrange_rows(u, -1, leads.size)
    gain = (J @ A)[:n_fine]
    cov = error_scale * (J @ cov_c @ J.T)[:n_cov, :n_cov]
    return ARStateSpace(a, float(q), float(r), F, Q, H, gain, cov, P, float(error_scale))


def fit_ar_model(data, dt: float, config: WaveForecastConfig, n_fine: int,
                 n_cov: int) -> ARStateSpace:
    """Burg AR fit (pooled over the decimation phases) + state space, from grid samples.

    ``data``: the newest grid samples, oldest first (the forecaster passes its last
    ``fit_samples``).  The error covariance carries the fit's :func:`fpe_factor`, so a
    young model (36-120 s of history) is not taken for a known one.  Pure: depends on
    nothing but its arguments.
    """
    c = config
    d = c.decimation
    data = np.asarray(data, dtype=float)
    rev = data[::-1]
    a, q = burg_segments([rev[o::d][::-1] for o in range(d)], c.order)
    if c.measurement_noise_m is None:
        r = noise_floor_variance(data, dt, c.noise_band_hz)
    else:
        r = float(c.measurement_noise_m) ** 2
    # floors keep the Riccati recursion and S = HPH' + R regular on noise-free records
    var = float(np.dot(data, data) / data.size)
    r = max(r, 1e-8 * var)
    q = max(q, 1e-10 * var)
    return build_state_space(a, q, r, d, n_fine, n_cov,
                             error_scale=fpe_factor(data.size // d, c.order))


class KalmanWaveForecaster:
    """Online AR/Kalman forecaster of the probe elevation on a uniform grid of step ``dt``.

    Call :meth:`step` once per grid sample with the sample and a ``history(n)`` callable that
    returns the last ``min(n, available)`` grid samples, oldest first, including this one.
    After a step, ``ready`` says whether a model exists; ``x`` is the newest filter state and
    ``model.gain @ x`` the forecast over leads dt..n_fine*dt.  ``version`` changes at each refit.
    """

    def __init__(self, dt: float, config: WaveForecastConfig | None = None, n_cov: int = 0,
                 defer_refits: bool = False):
        self.dt = float(dt)
        self.defer_refits = bool(defer_refits)
        self.config = config or WaveForecastConfig()
        c = self.config
        self.n_fine = int(round(c.horizon_s / self.dt))
        self.n_cov = max(int(n_cov), self.n_fine)
        self.fit_samples = int(round(c.fit_window_s / self.dt))
        self.min_fit_samples = max(int(round(c.min_fit_s / self.dt)),
                                   c.order * c.decimation + c.decimation,
                                   (2 * c.order + 2) * c.decimation)
        self.refit_samples = max(1, int(round(c.refit_interval_s / self.dt)))
        self.history_needed = max(self.fit_samples, self.min_fit_samples)
        self.version = 0
        self.refits = 0
        self.reset()

    def reset(self) -> None:
        """Forget the filters and the model (after a long gap)."""
        self.model: ARStateSpace | None = None
        self._filters: list[PhaseFilter] = []
        self._k = -1  # grid samples seen since reset - 1
        self._since_fit = 0
        self._current = 0
        self.version += 1

    @property
    def ready(self) -> bool:
        return self.model is not None

    @property
    def x(self) -> np.ndarray:
        """Newest filter state (p,), m."""
        return self._filters[self._current].x[:, 0]

    def fit(self, data) -> ARStateSpace:
        """Model fitted to ``data`` (the newest grid samples, oldest first): a pure function
        of the data and the configuration, safe to run in another thread
        (:func:`fit_ar_model`)."""
        return fit_ar_model(data, self.dt, self.config, self.n_fine, self.n_cov)

    def _fit(self, history: Callable[[int], np.ndarray]) -> ARStateSpace:
        self.refits += 1
        return self.fit(history(self.fit_samples))

    @property
    def refit_due(self) -> bool:
        """A periodic refit is due (``defer_refits``: the caller runs :meth:`fit` on a copy of
        the last ``fit_samples`` and hands the model to :meth:`install` later)."""
        return self.model is not None and self._since_fit >= self.refit_samples

    def refit_started(self) -> None:
        """The caller took the data of a due refit: the next one is due refit_interval later."""
        self._since_fit = 0

    def install(self, model: ARStateSpace) -> None:
        """Swap in a refitted model (the filters keep their state and covariance)."""
        if self.model is None:
            raise RuntimeError("install() needs the initial model (after a reset, step())")
        self.model = model
        self._set_model(model)
        self.refits += 1
        self.version += 1

    def step(self, eta: float, history: Callable[[int], np.ndarray]) -> None:
        """Advance by one grid sample ``eta`` (m): refit if due, else Kalman predict + update.

        The first fit (no model yet: after construction or :meth:`reset`) is always done here.
        With ``defer_refits`` the periodic refits are the caller's (:attr:`refit_due`,
        :meth:`refit_started`, :meth:`fit`, :meth:`install`).
        """
        c = self.config
        d = c.decimation
        self._k += 1
        self._since_fit += 1
        if self.model is None:
            data = history(self.min_fit_samples)
            if len(data) < self.min_fit_samples:
                return
            self.model = self._fit(history)
            self._init_filters(history)
            self._since_fit = 0
            self.version += 1
            return
        if not self.defer_refits and self._since_fit >= self.refit_samples:
            self.model = m = self._fit(history)
            self._set_model(m)
            self._since_fit = 0
            self.version += 1
        self._current = self._k % d
        self._filters[self._current].step(eta)

    def _set_model(self, m: ARStateSpace) -> None:
        """The filters' matrices for model m (one R object: they share P's steps)."""
        R = np.array([[m.r]])
        for kf in self._filters:
            kf.F, kf.Q, kf.R = m.F, m.Q, R

    def _init_filters(self, history) -> None:
        """One filter per coarse phase, state taken from the record, P = steady-state P0
        (one :class:`~.phase_filter.Covariance`: equal P, so one step for all)."""
        c, m = self.config, self.model
        d, p = c.decimation, c.order
        data = np.asarray(history(d * p + d), dtype=float)
        self._filters = []
        for _ in range(d):
            kf = PhaseFilter(p)
            kf.H = m.H
            self._filters.append(kf)
        self._set_model(m)
        self._filters[0].P = m.p0.copy()
        for kf in self._filters[1:]:
            kf.share_covariance(self._filters[0])
        for o in range(d):  # filter of phase (k - o) mod d last saw sample k - o
            f = (self._k - o) % d
            idx = data.size - 1 - o - d * np.arange(p)
            self._filters[f].x = data[idx].reshape(p, 1).copy()
        self._current = self._k % d

    def forecast(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean (m) and std (m) of eta at t + m dt, m = 1..n_fine (std from the model)."""
        if self.model is None:
            raise RuntimeError("no wave model yet")
        mean = self.model.gain @ self.x
        n = min(self.n_fine, self.model.error_cov.shape[0])
        std = np.sqrt(np.clip(np.diag(self.model.error_cov)[:n], 0.0, None))
        return mean, std
