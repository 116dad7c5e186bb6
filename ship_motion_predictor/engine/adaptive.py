"""Adaptive correction of the hybrid pitch (or heave) prediction, learnt online from the
measured pitch (or CG heave): one class for either motion, theta below.

Per grid sample k and coarse horizon h_c (every ``horizon_step_s``, 0..T_max):

  theta_hat(k + h_c) = p_c(k) + a_c x_c(k)' beta_c            (p_c: the hybrid prior)

x_c = [r_c | z_theta | z_p], all known at k:

* r_c,b (2B): the probe record and its Kalman forecast through the kernels of
  T(w_e) phi_b(w_e) and i T(w_e) phi_b(w_e) (B hat functions phi_b in w_e, a partition of
  unity, nodes relative to :func:`~.adaptive_regressors.reference_omega`): a complex gain
  correction T (1 + sum_b c_b phi_b) of the transfer function, incl. the non-causal part
  K(s < 0) on the forecast;
* z_theta (2Q): the measured motion theta_m(k - d_p - j), j < L, through zero-DC damped
  cos/sin filters (so an IMU bias or a slow heave drift never enters); z_p (2Q): the prior
  nowcast p_0 alike.

Honest in time: the target theta_m(g) is stored with the x_c of the prediction made at
g - h_c at grid sample g + d_u; every ``solve_interval_s`` the targets stored since go to a
background job (:func:`~.adaptive_learning.learn`: forgetting least squares shrunk to the
prior, outlier rejection, Huber weights, skill against the prior) whose result is installed
``solve_delay_s`` later, so live, replay and offline runs agree.  beta = 0 (the hybrid) at
start; a_c = 1 only while horizon c's shadow error beats the prior's (else the fall-back).
Std: the EW rms of the shadow errors against the measured motion over ``skill_fast_s`` (60 s:
it follows the error as the model improves), s; for a measurement that states its error
variance r (heave), sqrt(max(s^2 - r, ``std_floor``^2 s^2)).  The equations:
docs/how_it_works.md.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .adaptive_learning import LEARN_COUNTS, LearnJob, LearnState, LearnTarget, learn, settings_from
from .adaptive_regressors import (
    NO_INSTANT,
    GridRing,
    block_sums,
    correction_kernels,
    interpolation_rows,
    kernel_rows,
    motion_bank,
    reference_omega,
)
from .status import AdaptiveHorizons, AdaptiveStatus


@dataclass
class AdaptiveConfig:
    """Settings of :class:`AdaptiveCorrection` (SI; frequencies relative to the RAO peak)."""

    basis_nodes: tuple = tuple(np.geomspace(0.45, 2.4, 12))  #: hat nodes / w_e of |T| peak
    bank_omegas: tuple = (0.8, 1.15, 1.6)  #: pitch-filter frequencies / w_e of |T| peak
    bank_tau_s: float = 3.0  #: decay of the pitch filters, s
    history_s: float = 12.0  #: L: measured pitch history used, s
    pitch_delay_s: float = 0.1  #: d_p: newest pitch used at grid sample k is k - d_p
    target_delay_s: float = 0.1  #: d_u: target g is learnt at grid sample g + d_u (>= d_p)
    horizon_step_s: float = 1.0  #: coarse horizons (cubic interpolation in between)
    past_block: int = 2  #: r on sums of this many probe samples (the kernels are smooth)
    noncausal_s: float = 5.0  #: K(s < 0) span applied to the forecast in r
    forgetting_s: float = 1200.0  #: memory of A, b (l = exp(-dt / forgetting_s))
    prior_samples: float = 300.0  #: n_0: the prior (beta = 0) weighs as this many samples ...
    prior_memory_s: float = 60.0  #: ... forgotten with this time constant (of updates)
    ridge: float = 1e-6  #: rho, relative to diag(A)
    solve_interval_s: float = 1.0
    solve_delay_s: float = 1.0
    skill_s: float = 300.0  #: memory of the skill / std statistics
    skill_fast_s: float = 60.0  #: memory of the skill the fall-back is decided on
    min_samples: int = 600  #: updates per horizon before it may be used
    enter_skill: float = 0.97  #: use a horizon when rms(shadow) < this x rms(prior) ...
    leave_skill: float = 1.0  #: ... and fall back when above this
    huber_sigma: float = 3.0  #: Huber weight beyond this many robust stds
    outlier_sigma: float = 6.0  #: reject a target (or pitch sample) beyond this ...
    outlier_rate_s: float = 5.0  #: ... unless the share of such (EW, this memory) ...
    change_rate: float = 0.3  #: ... exceeds this: then it is a change, taken
    frozen_s: float = 0.5  #: an exactly repeated pitch this long is a frozen IMU
    fill_s: float = 1.0  #: the nowcast stands in for at most this much bad pitch in a row
    pitch_limit_rad: float = math.radians(30.0)
    heave_limit_m: float = 20.0  #: the heave correction's range check
    #: the heave filters are blind to a polynomial of this degree (the sensor's slow error)
    heave_detrend: int = 1
    std_floor: float = 0.5  #: the std, less the stated error variance, is >= this x the rms


@dataclass
class AdaptiveOutput:
    trajectory: np.ndarray  #: (n_h,) corrected pitch trajectory, rad
    std: np.ndarray | None  #: (n_h,) stated std, rad (None: no statistics yet, use the prior's)
    active: np.ndarray  #: (n_c,) coarse horizons whose correction is used


COUNTERS = ("steps", "pitch_received", "pitch_invalid", "pitch_frozen", "pitch_outliers",
            "targets_missing", "reduced_steps", "learn_jobs")


class _Done:
    """A result computed at once (the interface of a runner's future)."""

    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value


@dataclass(slots=True)
class NowcastErrors:
    """Running sums of the measured pitch's errors against the published nowcast (the spike
    screen's reference)."""

    weight: float = 0.0  #: EW weight (skill_fast_s)
    e2: float = 0.0  #: EW squared error, clipped at the outlier bound, rad^2
    count: int = 0  #: errors seen
    outlier_share: float = 0.0  #: EW share beyond the outlier bound (outlier_rate_s)


class AdaptiveCorrection:
    """Online correction of the hybrid prediction (see the module docstring).

    Per grid sample k the engine calls :meth:`push_pitch` for the measured pitch it has on the
    grid and :meth:`step` with the probe window (n_taps samples, oldest first), the wave
    forecast (leads 1..n_fine) and the prior trajectory/std (the hybrid's).  ``runner``: any
    object with ``submit(fn, *args)`` returning a future (the engine's runners); None runs the
    learning job at once (its result is still installed ``solve_delay_s`` later).
    ``motion``: "pitch" (rad, the kernel K_theta) or "heave" (m, K_z).
    """

    def __init__(self, kernel, dt: float, n_taps: int, n_h: int, n_fine: int,
                 config: AdaptiveConfig | None = None, runner=None, motion: str = "pitch"):
        self.config = c = config or AdaptiveConfig()
        self.runner, self.motion = runner, motion
        self.limit = c.heave_limit_m if motion == "heave" else c.pitch_limit_rad
        self._r_w = self._r_sum = 0.0  # EW weight and sum of the stated error variance
        self.dt, self.n_taps, self.n_h, self.n_fine = float(dt), n_taps, n_h, n_fine
        step = max(1, min(int(round(c.horizon_step_s / dt)), n_h - 1 or 1))
        while (n_h - 1) % step:
            step -= 1
        self.h_c = np.arange(0, n_h, step)
        self._hs = slice(0, n_h, step)  # h_c as a slice (a view, not a gather)
        self.n_c = self.h_c.size
        self._all = np.arange(self.n_c)
        self.M = interpolation_rows(n_h, step, cubic=True)
        self.M_lin = interpolation_rows(n_h, step, cubic=False)
        self.d_p = max(0, int(round(c.pitch_delay_s / dt)))
        self.d_u = max(self.d_p, int(round(c.target_delay_s / dt)))
        self.L = max(2, int(round(c.history_s / dt)))
        self._max_fill = int(round(c.fill_s / dt))
        self._lam_nc = math.exp(-dt / c.skill_fast_s)
        self._lam_r = math.exp(-dt / c.outlier_rate_s)
        self.solve_every = max(1, int(round(c.solve_interval_s / dt)))
        # a result is installed before the next snapshot is taken (which starts from it)
        self.solve_delay = min(max(1, int(round(c.solve_delay_s / dt))), self.solve_every)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._set_kernel(kernel)
        self.state = LearnState.empty(self.n_c, self.p)
        self._targets: list = []
        self._jobs: deque = deque()
        self.reset_stream()

    def kernel_matrices(self, kernel) -> tuple[np.ndarray, np.ndarray, int]:
        """(W, G, past columns) of the regressors for ``kernel``: pure (reads only the fixed
        sizes), so a background job can compute them for a kernel swap."""
        c = self.config
        n_nc = int(round(c.noncausal_s / self.dt))
        past, fore = kernel_rows(correction_kernels(kernel, c.basis_nodes), self.h_c,
                                 self.n_taps, self.n_fine, n_nc, self.dt, c.past_block)
        W = np.concatenate([past, fore], axis=1).astype(np.float32)  # half the bytes
        peak = reference_omega(kernel)
        G = motion_bank(peak * np.asarray(c.bank_omegas), c.bank_tau_s, self.L, self.dt,
                        c.heave_detrend if self.motion == "heave" else 0)
        return W, np.ascontiguousarray(G[:, ::-1]), past.shape[1]  # G on oldest-first

    def _set_kernel(self, kernel, matrices=None) -> None:
        c = self.config
        self.n_r = 2 * len(c.basis_nodes)
        self.W, self.G, self._n_past = matrices or self.kernel_matrices(kernel)
        self.n_z = self.G.shape[0]
        self.p = self.n_r + 2 * self.n_z
        self._v = np.zeros(self.W.shape[1], np.float32)
        self._wv = np.zeros(self.W.shape[0], np.float32)  # W v, per sample
        self.settings = settings_from(c, self.dt, self.n_r)

    def reset_stream(self) -> None:
        """Forget stored predictions and histories (after a long gap); keep what was learnt."""
        n_s = self.n_h + self.d_u + 1
        self._slot_k = np.full(n_s, NO_INSTANT, dtype=np.int64)
        self._X = np.zeros((n_s, self.n_c, self.p))
        # per slot and coarse horizon: the prior p_c, the correction, the one published
        self._prior, self._corr, self._pub = (np.zeros((n_s, self.n_c)) for _ in range(3))
        self._flat = [a.reshape(n_s * self.n_c, *a.shape[2:])  # views, row = (slot, c)
                      for a in (self._X, self._prior, self._corr, self._pub)]
        self._now = [0.0] * n_s  # published nowcast (fine horizon 0)
        self._slot_list = [int(NO_INSTANT)] * n_s  # _slot_k as a list (scalar access)
        self._n_s = n_s
        size = self.L + self.d_u + self.n_h + 8
        self._pitch, self._p0 = GridRing(size), GridRing(size)
        self._screened = self._last_k = int(NO_INSTANT)
        self._frozen_run = self._fill_run = 0
        self._nc = NowcastErrors()
        self._last_y = math.nan

    def reconfigure(self, kernel, carry: float = 0.0, matrices=None) -> None:
        """New prior kernel (speed, heading): new regressors (``matrices``: precomputed by
        :meth:`kernel_matrices`); the sums x ``carry`` kept (0: start again from the prior).
        Jobs in flight are dropped."""
        self._set_kernel(kernel, matrices)
        self.state = self.state.scaled(carry) if carry > 0 else LearnState.empty(self.n_c, self.p)
        self._targets, self._jobs = [], deque()
        self.reset_stream()

    def adopt(self, previous: AdaptiveCorrection, carry: float = 1.0) -> None:
        """Take over what ``previous`` learnt (its sums x ``carry`` if < 1), e.g. when the
        node swaps in a rebuilt engine; this one's jobs in flight are dropped, its stored
        targets are learnt by the next job."""
        if previous.state.A.shape != self.state.A.shape:
            return  # other settings (basis, pitch filters): start from the prior
        self.state = previous.state if carry >= 1.0 else previous.state.scaled(carry)
        self._jobs.clear()

    # --------------------------------------------------------------- data path
    def push_pitch(self, g: int, y: float, error_var: float = 0.0) -> None:
        """Measured motion (pitch rad bow-down +, heave m up; ``error_var``: its stated error
        variance) of grid instant ``g`` (increasing); checked for range and a frozen IMU here,
        for spikes (against the published nowcast) when first used.  An unusable sample or a
        short gap (<= ``fill_s``) is filled in by the nowcast in the histories (never learnt
        from); a longer one falls back to the r-only model."""
        c = self.config
        self.counters["pitch_received"] += 1
        y = float(y)
        if error_var > 0.0:
            self._r_w = self._lam_nc * self._r_w + 1.0
            self._r_sum = self._lam_nc * self._r_sum + float(error_var)
        ring = self._pitch
        if ring.newest != NO_INSTANT and ring.newest < g - 1 <= ring.newest + self._max_fill:
            for j in range(ring.newest + 1, g):  # a short gap: placeholders to fill in
                ring.put(j, 0.0, False, pending=True)
        ok = math.isfinite(y) and abs(y) <= self.limit
        self.counters["pitch_invalid"] += not ok
        self._frozen_run = self._frozen_run + 1 if ok and y == self._last_y else 0
        self._last_y = y
        frozen = int(math.ceil(c.frozen_s / self.dt - 1e-9))
        if self._frozen_run >= frozen:
            self.counters["pitch_frozen"] += 1
            if self._frozen_run == frozen:  # the whole run is suspect
                for j in range(g - frozen, g):
                    ring.invalidate(j)
            ring.put(g, 0.0, False)
            return
        ring.put(g, y if ok else 0.0, ok, pending=not ok)

    def step(self, k: int, window, forecast, prior_traj, prior_std=None) -> AdaptiveOutput:
        """Grid sample k: store the target due (k - d_u), then predict from data up to k."""
        self.counters["steps"] += 1
        while self._jobs and self._jobs[0][0] <= k:
            self.state = self._jobs.popleft()[1].result()
        st = self.state
        self._last_k = k
        self._screen(k - self.d_p)
        self.update(k - self.d_u)
        prior_traj = np.asarray(prior_traj, float)
        s = k % self._slot_k.size
        x = self.regressors(window, forecast, out=self._X[s])
        g = k - self.d_p
        full = self._pitch.complete(g, self.L) and self._p0.complete(k - 1, self.L)
        if full:
            x[:, self.n_r:self.n_r + self.n_z] = self.G @ self._pitch.last(g, self.L)
            x[:, self.n_r + self.n_z:] = self.G @ self._p0.last(k - 1, self.L)
        else:
            x[:, self.n_r:] = 0.0
            self.counters["reduced_steps"] += 1
        corr = np.einsum("cp,cp->c", x, st.beta if full else st.beta_r)
        np.minimum(np.maximum(corr, st.neg_bound, out=corr), st.bound, out=corr)  # <= 3 rms
        pub = corr if st.all_active else np.where(st.active, corr, 0.0)
        traj = prior_traj + self.M @ pub
        std = None
        if prior_std is not None and st.any_active:
            prior_std = np.asarray(prior_std, float)
            rms = st.rms
            if self._r_w > 0.0:  # the measurement's own error is not the prediction's
                r = self._r_sum / self._r_w
                rms = np.sqrt(np.maximum(st.rms2 - r, self.config.std_floor**2 * st.rms2))
            ratio = rms / np.maximum(prior_std[self._hs], 1e-300)
            ratio = ratio if st.all_active else np.where(st.active, ratio, 1.0)
            std = prior_std * (self.M_lin @ ratio)
        self._slot_k[s] = self._slot_list[s] = k
        self._prior[s], self._corr[s], self._pub[s] = prior_traj[self._hs], corr, pub
        self._now[s] = float(traj[0])
        p0 = float(prior_traj[0])
        self._p0.put(k, p0, math.isfinite(p0))
        if k % self.solve_every == 0:
            job = self.snapshot()
            handle = (self.runner.submit(learn, job) if self.runner is not None
                      else _Done(learn(job)))
            self._jobs.append((k + self.solve_delay, handle))
        return AdaptiveOutput(traj, std, st.active.copy())

    def regressors(self, window, forecast, out=None) -> np.ndarray:
        """(n_c, p) x with r filled (z left as they are; zeros in a new array): window = the
        last n_taps probe samples, oldest first (m); forecast = eta_hat, leads 1..n_fine (m)."""
        v = self._v
        v[:self._n_past] = block_sums(window, self._n_past, self.config.past_block)
        v[self._n_past:] = forecast
        x = np.zeros((self.n_c, self.p)) if out is None else out
        x[:, :self.n_r] = np.matmul(self.W, v, out=self._wv).reshape(self.n_c, self.n_r)
        return x

    def update(self, g: int) -> int:
        """Store the measured pitch of instant g as the target of every horizon c predicted at
        g - h_c (learnt by the next job); only at grid sample g + d_u or later."""
        if self._last_k == NO_INSTANT or g > self._last_k - self.d_u:
            raise ValueError(f"target {g} is not due before grid sample {g + self.d_u}")
        if not (self._pitch.valid(g) and g <= self._screened):
            self.counters["targets_missing"] += 1
            return 0
        src = g - self.h_c
        slots = src % self._slot_k.size
        ok = self._slot_k[slots] == src
        sel = self._all if ok.all() else np.flatnonzero(ok)
        if not sel.size:
            return 0
        f = (slots if sel is self._all else slots[sel]) * self.n_c + sel  # flat (slot, c)
        X, pr, co, pu = self._flat
        self._targets.append(LearnTarget(self._pitch.v[g % self._pitch.size], sel, X[f],
                                         pr[f], co[f], pu[f]))
        return int(sel.size)

    def snapshot(self) -> LearnJob:
        """The job of the targets stored since the last one (for :func:`learn`; install its
        result at a fixed later grid sample, before the next snapshot)."""
        job = LearnJob(self.state, self._targets, self.settings)
        self._targets = []
        self.counters["learn_jobs"] += 1
        return job

    def _screen(self, g: int) -> None:
        """Decide the pitch instants up to g (the newest the history uses): a measurement
        farther than ``outlier_sigma`` robust stds from the nowcast published for it is a spike
        (unless such are frequent: a change); spikes and invalid samples are filled in by that
        nowcast (at most ``fill_s`` in a row)."""
        ring, c = self._pitch, self.config
        first = g - self._max_fill - 1
        if self._screened + 1 < first:  # instants never screened (no steps): unusable
            ring.bad = max(ring.bad, first - 1)
        nc = self._nc
        for j in range(max(self._screened + 1, first), g + 1):
            if not ring.has(j):
                continue
            s = j % self._n_s
            known = self._slot_list[s] == j
            if known and ring.valid(j):
                e2 = (ring.value(j) - self._now[s]) ** 2
                lim2 = c.outlier_sigma**2 * nc.e2 / nc.weight if nc.count >= 50 else math.inf
                over = e2 > lim2
                nc.outlier_share = self._lam_r * nc.outlier_share + (1.0 - self._lam_r) * over
                nc.weight = self._lam_nc * nc.weight + 1.0
                nc.e2 = self._lam_nc * nc.e2 + min(e2, lim2)
                nc.count += 1
                if over and nc.outlier_share < c.change_rate:
                    ring.invalidate(j, pending=True)
                    self.counters["pitch_outliers"] += 1
            if ring.valid(j):
                self._fill_run = 0
            elif known and self._fill_run < self._max_fill:
                ring.fill(j, self._now[s])
                self._fill_run += 1
            else:
                ring.invalidate(j)
        self._screened = max(self._screened, g)

    def status(self, horizon_s: float | None = None) -> AdaptiveStatus:
        """Diagnostics: state, effective samples, correction size and skill against the prior
        (sqrt of EW mean squares, per coarse horizon; ``horizon_s`` picks one for the summary)."""
        st = self.state
        sk = st.skill
        seen = sk.weight > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            skill = np.where(seen, np.sqrt(sk.shadow_e2 / sk.prior_e2), np.nan)
            size = np.where(seen, np.sqrt(sk.correction2 / sk.pitch2), np.nan)
            rms = np.where(seen, np.sqrt(sk.shadow_e2 / sk.weight), np.nan)
        if st.active.any():
            state = "adapted" if st.active.all() else "partly adapted"
        elif st.counts["fallbacks"]:
            state = "fallback"
        else:
            state = "learning" if st.updates.any() else "prior"
        i = int(np.argmin(np.abs(self.h_c * self.dt - (horizon_s or 0.0))))
        per_horizon = AdaptiveHorizons((self.h_c * self.dt).tolist(), skill.tolist(),
                                       st.n.tolist(), st.active.tolist())
        return AdaptiveStatus(
            state=state, horizon_s=float(self.h_c[i] * self.dt),
            effective_samples=float(st.n[i]), skill_vs_prior=float(skill[i]),
            correction_size=float(size[i]), rms_error_rad=float(rms[i]),
            active=bool(st.active[i]), active_horizons=int(st.active.sum()),
            per_horizon=per_horizon,
            counters={**self.counters, **{k: st.counts[k] for k in LEARN_COUNTS}})
