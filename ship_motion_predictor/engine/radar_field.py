"""Phase-resolved reconstruction of the wave field from wave-radar scans and the probe record.

The field (earth frame ENU, E east / N north, m; t trial time, s) is modelled on a fixed grid
of M components j = (w_j, beta_j) obeying deep-water dispersion k_j = w_j^2 / g, beta_j the
ENU direction the component comes FROM (the simulator's convention):

    eta(t, E, N) = sum_j Re{c_j e^{i phi_j}},  phi_j = w_j t + k_j (E cos beta_j + N sin beta_j)

The unknowns x = [Re c, Im c] (2M, m) enter linearly: eta = A x with rows
[cos phi, -sin phi].  Every observation (a radar cell z / g_hat at its instant and earth point,
a probe sample) adds A' W A and A' W z to exponentially forgotten normal equations
(memory ``memory_s``: a real component between grid frequencies drifts against its grid
neighbours, so old data must fade).  The posterior (Gaussian prior x ~ N(0, diag(p)), p_j the
energy S(w_j, beta_j) dw dbeta of the component, estimated online from the solutions):

    P = (N + diag(1/p))^-1,   x_hat = P b                                       (ridge / MAP)

Radar and probe are kept in separate normal equations: the radar's unknown gain g scales its
elevation, so the radar-only solution at the probe's position calibrates g against the
probe (:class:`GainEstimate`), and the joint solve uses N_r / g^2 + N_p, b_r / g + b_p.
Pure functions and immutable states: a solve is a background job (:mod:`.radar_lookahead`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..physics.units import G


def _linalg():
    """scipy.linalg, imported when a field is first solved (the CLI starts without scipy)."""
    from scipy import linalg

    return linalg


@dataclass(frozen=True)
class RadarFieldConfig:
    """Grid, memory and weights of the reconstruction (SI: rad/s, rad, s, m)."""

    n_frequencies: int = 40
    omega_min_rad_s: float = 0.25
    omega_max_rad_s: float = 1.10
    #: odd: one direction on the mean wave direction (the engine's waves-from estimate)
    n_directions: int = 9
    direction_span_rad: float = math.radians(120.0)  #: full span about the mean direction
    #: only cells within this distance of the line through the ship along the mean wave
    #: direction are fitted: the waves that reach the ship come from there, and a coarse
    #: direction grid cannot represent the whole sector (docs: "Look-ahead")
    corridor_m: float = 300.0
    memory_s: float = 25.0  #: e-folding time of the normal equations
    max_range_m: float = 2000.0  #: cells farther from base_link (horizontally) are not used
    radar_noise_factor: float = 0.35  #: assumed radar noise std / rms elevation (weights)
    probe_noise_m: float = 0.05  #: assumed probe error std (weights)
    probe_stride: int = 5  #: probe grid samples per fitted probe sample (0.5 s at 10 Hz)
    prior_memory_s: float = 120.0  #: EW memory of the online spectrum prior
    gain_memory_s: float = 120.0  #: EW memory of the gain estimate
    gain_bounds: tuple = (0.5, 2.0)

    @property
    def n_components(self) -> int:
        return self.n_frequencies * self.n_directions


@dataclass(frozen=True)
class FieldGrid:
    """The M components: frequency (rad/s), wavenumber (rad/m), FROM direction (ENU rad)."""

    omega: np.ndarray
    k: np.ndarray
    beta: np.ndarray
    d_omega: float
    d_beta: float

    @classmethod
    def about(cls, config: RadarFieldConfig, mean_from_rad: float) -> FieldGrid:
        nf, nd = config.n_frequencies, config.n_directions
        w_edges = np.linspace(config.omega_min_rad_s, config.omega_max_rad_s, nf + 1)
        w = 0.5 * (w_edges[1:] + w_edges[:-1])
        span = config.direction_span_rad if nd > 1 else 0.0
        d_b = span / nd if nd > 1 else 2 * math.pi
        b = mean_from_rad + (np.arange(nd) + 0.5) * d_b - 0.5 * span if nd > 1 else \
            np.array([mean_from_rad])
        ww, bb = np.meshgrid(w, b, indexing="ij")
        ww, bb = ww.ravel(), bb.ravel()
        return cls(ww, ww**2 / G, bb, float(w_edges[1] - w_edges[0]), float(d_b))

    @property
    def size(self) -> int:
        return self.omega.size

    def phases(self, t, e, n) -> np.ndarray:
        """(points, M) phi_j at the points' instants and earth positions (float64)."""
        t, e, n = (np.asarray(a, float).ravel() for a in (t, e, n))
        kc, ks = self.k * np.cos(self.beta), self.k * np.sin(self.beta)
        return t[:, None] * self.omega[None, :] + e[:, None] * kc[None, :] + \
            n[:, None] * ks[None, :]

    def rows(self, t, e, n) -> np.ndarray:
        """(points, 2M) design rows [cos phi, -sin phi] (float32 trigonometry of the phases
        reduced mod 2 pi in float64; the normal equations are summed in float64)."""
        ph = np.mod(self.phases(t, e, n), 2 * np.pi).astype(np.float32)
        out = np.empty((ph.shape[0], 2 * ph.shape[1]), np.float32)
        np.cos(ph, out=out[:, :ph.shape[1]])
        np.sin(ph, out=out[:, ph.shape[1]:])
        np.negative(out[:, ph.shape[1]:], out=out[:, ph.shape[1]:])
        return out


@dataclass(frozen=True)
class Normals:
    """Forgotten normal equations A' W A, A' W z of one sensor, as of ``t_s``."""

    ata: np.ndarray
    atz: np.ndarray
    t_s: float
    weight: float = 0.0  #: forgotten count of observations

    @classmethod
    def empty(cls, n_unknowns: int, t_s: float = -math.inf) -> Normals:
        return cls(np.zeros((n_unknowns, n_unknowns)), np.zeros(n_unknowns), t_s)

    def add(self, t_s: float, rows: np.ndarray, z: np.ndarray, w: float,
            memory_s: float) -> Normals:
        """New normals: these forgotten to ``t_s`` (factor e^{-dt / memory}) plus rows/z with
        weight w (1 / noise variance)."""
        lam = math.exp(-(t_s - self.t_s) / memory_s) if math.isfinite(self.t_s) else 0.0
        ata = lam * self.ata
        atz = lam * self.atz
        if rows.shape[0]:
            r32 = np.asarray(rows, np.float32)
            ata = ata + w * (r32.T @ r32).astype(np.float64)
            atz = atz + w * (np.asarray(rows, np.float64).T @ z)
        return Normals(ata, atz, float(t_s), lam * self.weight + rows.shape[0])

    def decayed(self, t_s: float, memory_s: float) -> Normals:
        return self.add(t_s, np.zeros((0, self.atz.size)), np.zeros(0), 0.0, memory_s)


@dataclass(frozen=True)
class FieldSolution:
    """x_hat (2M, m) at ``t_s`` and the Cholesky factor L of the posterior precision
    (N + diag(1/p) = L L'; the covariance P = L'^-1 L^-1 is never formed)."""

    x: np.ndarray
    chol: np.ndarray
    t_s: float

    def variance(self, G: np.ndarray) -> np.ndarray:
        """diag(G P G') (rows of G), m^2 (or the rows' units squared)."""
        Y = _linalg().solve_triangular(self.chol, G.T, lower=True, check_finite=False)
        return np.sum(Y * Y, axis=0)

    def covariance(self, G: np.ndarray, H: np.ndarray) -> np.ndarray:
        """diag(G P H') row by row."""
        Yg = _linalg().solve_triangular(self.chol, G.T, lower=True, check_finite=False)
        Yh = _linalg().solve_triangular(self.chol, H.T, lower=True, check_finite=False)
        return np.sum(Yg * Yh, axis=0)

    def joint(self, G: np.ndarray) -> np.ndarray:
        """G P G' (rows x rows)."""
        Y = _linalg().solve_triangular(self.chol, G.T, lower=True, check_finite=False)
        return Y.T @ Y


def solve(ata: np.ndarray, atz: np.ndarray, prior_var: np.ndarray, t_s: float) -> FieldSolution:
    """MAP field: (N + diag(1/p)) x = b by Cholesky."""
    p = np.concatenate([prior_var, prior_var])
    A = ata + np.diag(1.0 / np.maximum(p, 1e-12))
    L = _linalg().cholesky(A, lower=True, check_finite=False)
    return FieldSolution(_linalg().cho_solve((L, True), atz, check_finite=False), L, float(t_s))


def flat_prior(grid: FieldGrid, variance_m2: float) -> np.ndarray:
    """A flat prior: variance_m2 shared by the M components (m^2 each)."""
    return np.full(grid.size, max(float(variance_m2), 1e-6) / grid.size)


def updated_prior(prior: np.ndarray, sol: FieldSolution, dt_s: float, memory_s: float,
                  total_m2: float) -> np.ndarray:
    """EW update of the prior energies E[|c_j|^2] / 2 from a solution's means (an empirical
    Bayes / relevance step: components the data do not support shrink), kept to a share
    >= 1e-4 of the total so no component is ever ruled out."""
    m = prior.size
    x = sol.x
    e = 0.5 * (x[:m]**2 + x[m:]**2)
    a = 1.0 - math.exp(-dt_s / memory_s)
    new = (1 - a) * prior + a * e
    return np.maximum(new, 1e-4 * total_m2 / m)


@dataclass
class GainEstimate:
    """g_hat = sum f^2 / sum f p, EW: f the radar-only field at the probe (radar units, a
    posterior mean), p the probe (m).  A posterior mean f of g eta satisfies E[f g eta] =
    E[f^2], so the regression of p on f has slope 1 / g whatever the ridge's shrinkage (the
    regression of f on p would be biased low by it).  None until enough evidence."""

    memory_s: float
    bounds: tuple
    sff: float = 0.0
    sfp: float = 0.0
    t_s: float = -math.inf
    samples: int = 0

    def update(self, t_s: float, f: np.ndarray, p: np.ndarray) -> GainEstimate:
        lam = math.exp(-(t_s - self.t_s) / self.memory_s) if math.isfinite(self.t_s) else 0.0
        return GainEstimate(self.memory_s, self.bounds, lam * self.sff + float(f @ f),
                            lam * self.sfp + float(f @ p), float(t_s),
                            self.samples + int(p.size))

    @property
    def value(self) -> float | None:
        if self.samples < 200 or self.sfp <= 0:
            return None
        lo, hi = self.bounds
        return float(min(max(self.sff / self.sfp, lo), hi))


@dataclass(frozen=True)
class FieldState:
    """Everything a solve carries to the next (immutable; replaced by each job)."""

    grid: FieldGrid
    radar: Normals
    probe: Normals
    prior: np.ndarray
    gain: GainEstimate
    solution: FieldSolution | None = None
    radar_only: FieldSolution | None = None
    rms_m: float = math.nan  #: rms elevation estimated from the probe (prior scale)
    scans: int = 0
    info: dict = field(default_factory=dict)
