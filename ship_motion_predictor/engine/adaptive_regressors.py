"""Regressors of :mod:`.adaptive`: transfer-function basis kernels, motion filters, horizon
interpolation, and a grid-indexed ring buffer (pure numpy)."""

from __future__ import annotations

import math

import numpy as np

from ..physics.kernel import phasors

NO_INSTANT = np.iinfo(np.int64).min  #: empty ring slot (no grid index is ever this)


def hat_basis(omega_e, nodes) -> np.ndarray:
    """(B, n) hat functions on ``nodes`` (flat beyond the ends): a partition of unity."""
    eye = np.eye(len(nodes))
    return np.array([np.interp(omega_e, nodes, eye[b]) for b in range(len(nodes))])


def reference_omega(kernel) -> float:
    """The frequency the basis and filters scale with (rad/s): the peak of |T| (pitch), of
    |T| w_e^2 for heave (its |T| is 1 at long waves; the acceleration RAO peaks near the
    ship's resonance, where pitch's |T| peaks too)."""
    a = np.abs(kernel.transfer)
    if getattr(kernel, "motion", "pitch") == "heave":
        a = a * np.asarray(kernel.omega_e) ** 2
    return float(kernel.omega_e[np.argmax(a)])


def correction_kernels(kernel, nodes_rel):
    """K_b(t) for T phi_b and i T phi_b, b < B (``kernel`` a :class:`~..physics.kernel.
    MotionKernel`; nodes relative to :func:`reference_omega`): a callable t -> (n_t, 2B),
    Eq. (34) with the modulated transfer."""
    peak = reference_omega(kernel)
    phi = hat_basis(kernel.omega_e, peak * np.asarray(nodes_rel, float))
    coef = kernel.weights * kernel.transfer / np.pi
    mod = np.stack([phi, 1j * phi], axis=1).reshape(-1, phi.shape[1])  # (2B, n_w)
    cols = (coef[None, :] * mod).T  # (n_w, 2B)

    def evaluate(t):
        t = np.asarray(t, float).reshape(-1)
        return np.real(phasors(kernel.omega_e, t) @ cols)
    return evaluate


def kernel_rows(kernels, horizons, n_taps: int, n_fore: int, n_nc: int, dt: float,
                block: int) -> tuple[np.ndarray, np.ndarray]:
    """Stacked weights (row = (horizon, kernel)): past on the sums of ``block`` consecutive
    lags, oldest block first (weight: the block's mean of K(h + j) dt; block 1 = Eq. 39),
    forecast on leads m = 1..n_fore with m <= h + n_nc (K(h - m) dt, incl. K(s < 0))."""
    lo, hi = -n_fore, int(max(horizons)) + n_taps
    kd = kernels(np.arange(lo, hi) * dt) * dt  # (n_t, n_r): K(s) dt at s = i dt
    n_b = n_taps // block
    lags = np.arange(n_b * block).reshape(n_b, block)
    m = np.arange(1, n_fore + 1)
    past = np.concatenate([kd[h + lags - lo].mean(axis=1).T[:, ::-1] for h in horizons])
    fore = np.concatenate([np.where((m <= h + n_nc)[None, :], kd[h - m - lo].T, 0.0)
                           for h in horizons])
    return past, fore


def block_sums(window, n_blocks: int, block: int) -> np.ndarray:
    """Sums of ``block`` consecutive samples of the newest n_blocks x block of ``window``
    (oldest first), oldest block first."""
    w = np.asarray(window, float)
    start = w.size - n_blocks * block
    out = w[start::block].copy()
    for i in range(1, block):
        out += w[start + i::block]
    return out


def motion_bank(omegas, tau_s: float, n_lags: int, dt: float, degree: int = 0) -> np.ndarray:
    """(2Q, L) damped cos/sin filters on lags j = 0..L-1 (newest first), blind to a
    polynomial of ``degree`` in the lag (0: zero DC; d: a slow drift leaks in as w^(d+1))."""
    t = np.arange(n_lags) * dt
    rows = [np.exp(-t / tau_s) * f(w * t) for w in omegas for f in (np.cos, np.sin)]
    G = np.array(rows)
    G = G - G.mean(axis=1, keepdims=True)
    if degree > 0:
        u = (t - t.mean()) / (t[-1] - t.mean())
        Q = np.linalg.qr(np.vander(u, degree + 1, increasing=True))[0]
        G = G - (G @ Q) @ Q.T
    return G


def interpolation_rows(n_h: int, step: int, cubic: bool) -> np.ndarray:
    """(n_h, n_c) Lagrange rows from coarse horizons 0, step, .. to every grid horizon."""
    n_c = (n_h - 1) // step + 1
    M = np.zeros((n_h, n_c))
    pts = min(4 if cubic else 2, n_c)
    for h in range(n_h):
        u = h / step
        lo = int(np.clip(math.floor(u) - (pts // 2 - 1), 0, n_c - pts))
        nodes = np.arange(lo, lo + pts)
        for i in nodes:
            M[h, i] = np.prod([(u - j) / (i - j) for j in nodes if j != i])
    return M


class GridRing:
    """Values by grid instant in a doubled ring (the last n in order as one slice).

    Each instant is ``ok`` (usable in a history: measured or filled in) and/or ``measured``
    (a valid measurement: a learning target).  ``bad`` is the newest instant that is missing
    or unusable, so the n instants up to g are all usable iff g - n + 1 > bad.  Instants are
    put in increasing order; one put ``pending`` (not usable yet) is decided later by
    :meth:`fill` or :meth:`invalidate`.
    """

    def __init__(self, size: int):
        self.size = size
        self.k = [int(NO_INSTANT)] * size  # lists: fast scalar access from Python
        self.v = np.zeros(2 * size)
        self.ok = [False] * size
        self.measured = [False] * size
        self.newest = self.bad = int(NO_INSTANT)

    def put(self, g: int, value: float, ok: bool, pending: bool = False) -> None:
        if g != self.newest + 1:
            self.bad = max(self.bad, g - 1)  # a gap (or the start), or out of order
        self.newest = max(self.newest, g)
        i = g % self.size
        self.k[i], self.v[i], self.v[i + self.size] = g, value, value
        self.ok[i] = self.measured[i] = ok
        if not (ok or pending):
            self.bad = max(self.bad, g)

    def has(self, g: int) -> bool:
        return self.k[g % self.size] == g

    def valid(self, g: int) -> bool:
        """A measurement of instant g is held."""
        i = g % self.size
        return self.k[i] == g and self.measured[i]

    def value(self, g: int) -> float:
        return float(self.v[g % self.size])

    def fill(self, g: int, value: float) -> None:
        """Instant g is no measurement, but ``value`` stands in for it in histories."""
        i = g % self.size
        self.v[i] = self.v[i + self.size] = value
        self.ok[i], self.measured[i] = True, False

    def invalidate(self, g: int, pending: bool = False) -> None:
        """Instant g is unusable (``pending``: until filled in)."""
        if self.has(g):
            i = g % self.size
            self.ok[i] = self.measured[i] = False
            if not pending:
                self.bad = max(self.bad, g)

    def last(self, g: int, n: int) -> np.ndarray:
        """Values of instants g - n + 1 .. g, oldest first (check with ``complete``)."""
        end = g % self.size + self.size + 1
        return self.v[end - n:end]

    def complete(self, g: int, n: int) -> bool:
        """The n instants up to g are all present and usable (n < size)."""
        return self.has(g) and self.ok[g % self.size] and g - n + 1 > self.bad
