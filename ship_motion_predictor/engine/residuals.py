"""Online scoring of the engine's own predictions against the measured pitch (or heave).

Per horizon, exponentially weighted means of e^2, of the analytic variance v stated with the
scored predictions, of theta^2 and of |e| <= std; the model-error term max(E_w[e^2] - E_w[v], 0)
is added to the std.  A measurement with a stated error variance r per sample (the measured
heave) scores e^2 - r, its term may be negative (``shrink_floor``: the published variance
max(v + term, shrink_floor v)).  The scores of target instant g enter it at grid sample
g + ``pitch_max_lag_s`` / dt, in order of g, so the std does not depend on how the pitch and
wave streams interleave.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .config import StreamingConfig
from .status import HorizonSkill, OnlineSkill

NO_SLOT = np.iinfo(np.int64).min  #: empty slot (no grid index is ever this)
#: a pitch stamp this close to a grid instant (grid steps) is on it: above the float rounding
#: of epoch stamps (~2.4e-7 s), so the pitch of instant k is known once its sample arrives
GRID_TOLERANCE_STEPS = 1e-4


@dataclass
class ResidualSums:
    """EW sums per horizon (arrays, or floats for one horizon)."""

    weight: np.ndarray
    e2: np.ndarray  #: squared errors, rad^2
    var: np.ndarray  #: stated analytic variances, rad^2
    y2: np.ndarray  #: measured theta^2, rad^2
    within_1sigma: np.ndarray  #: |e| <= the std stated with the prediction
    count: np.ndarray  #: scores made (not weighted)

    def copy(self) -> ResidualSums:
        return ResidualSums(*(a.copy() for a in (self.weight, self.e2, self.var, self.y2,
                                                  self.within_1sigma, self.count)))


PITCH_COUNTERS = ("pitch_received", "pitch_rejected", "pitch_scored", "pitch_late")


class OnlineResiduals:
    """Keeps the last predictions, scores them against :meth:`push_pitch`, folds the scores.

    ``names``: the counters of received, rejected, scored and late samples; ``shrink_floor``:
    None for the non-negative term, else the signed one with that floor (module docstring)."""

    def __init__(self, config: StreamingConfig, n_h: int, counters: dict,
                 on_grid_pitch: Callable[[int, float, float], None] | None = None,
                 names: tuple[str, str, str, str] = PITCH_COUNTERS,
                 shrink_floor: float | None = None):
        c = config
        self._received, self._rejected, self._scored, self._late = names
        self.shrink_floor = shrink_floor
        #: gets (grid index, value, its stated error variance) of each grid instant
        self.on_grid_pitch = on_grid_pitch
        self.dt = c.grid_dt_s
        self.max_gap_s = c.max_gap_s
        self.min_samples = c.residual_min_samples
        self.counters = counters
        self.n_h = n_h
        self._h_idx = np.arange(n_h)
        self._pitch_lag = max(0, int(round(c.pitch_max_lag_s / self.dt)))
        self._n_slots = n_h + self._pitch_lag
        self._decay = math.exp(-self.dt / c.residual_time_constant_s)
        # the measured pitch on the grid (kept across reset())
        self._p_last: tuple[float, float] | None = None  # (stamp, pitch) of the last sample
        self._p_next_k: int | None = None
        self._pg_k = np.full(self._n_slots, NO_SLOT, dtype=np.int64)
        self._pg_y = np.zeros(self._n_slots)
        self._pg_r = np.zeros(self._n_slots)  # stated error variance of the measurement
        self._r = 0.0  # that of the sample being interpolated
        self.reset()

    def reset(self) -> None:
        """Forget the predictions and scores (the predictor itself changed)."""
        n_h, n_s = self.n_h, self._n_slots
        self._slot_k = np.full(n_s, NO_SLOT, dtype=np.int64)  # grid index held by each slot
        self._slot_traj = np.zeros((n_s, n_h))  # trajectories of the last n_s predictions
        self._slot_var = np.zeros((n_s, n_h))  # their analytic variances
        self._slot_sd = np.zeros((n_s, n_h))  # their stated std (as published)
        # scores not yet folded into the sums, by target instant g (row g % n_s)
        self._q_g = np.full(n_s, NO_SLOT, dtype=np.int64)
        self._q_has = np.zeros((n_s, n_h), dtype=bool)
        self._q_e2 = np.zeros((n_s, n_h))
        self._q_v = np.zeros((n_s, n_h))
        self._q_c = np.zeros((n_s, n_h))
        self._q_y2 = np.zeros(n_s)
        self._fold_next: int | None = None  # first target instant not folded yet
        self.sums = ResidualSums(np.zeros(n_h), np.zeros(n_h), np.zeros(n_h), np.zeros(n_h),
                                 np.zeros(n_h), np.zeros(n_h, dtype=np.int64))
        self.model_err = np.zeros(n_h)  #: model-error variance term, rad^2 (heave: m^2)
        self.model_err_on = False
        self._model_err_all = False  # every horizon has residual_min_samples scores

    def discount(self, carry: float) -> None:
        """Keep ``carry`` of the statistics' weight (the predictor changed in part: a new
        kernel for new conditions); the model-error term and the counts stay."""
        s = self.sums
        for a in (s.weight, s.e2, s.var, s.y2, s.within_1sigma):
            a *= carry

    # ------------------------------------------------------------ predictions
    def forget(self, k: int) -> None:
        """Grid instant k has no valid prediction."""
        self._slot_k[k % self._n_slots] = NO_SLOT

    def published_std(self, var, std) -> np.ndarray:
        """The std to publish with a prediction that is not scored (warm start)."""
        if not self.model_err_on:
            return std
        if self.shrink_floor is None:
            return np.sqrt(var + self.model_err)
        return np.sqrt(np.maximum(var + self.model_err, self.shrink_floor * var))

    def keep(self, k: int, traj, var, std) -> np.ndarray:
        """The prediction made at grid instant k with its analytic std and variance (scored
        as its targets' pitch comes); returns the std to publish with it:
        sqrt(var + model-error term) once that is on."""
        std = self.published_std(var, std)
        self.store(k, traj, var, std)
        return std

    def store(self, k: int, traj, var, std) -> None:
        """Score the prediction ``traj`` made at grid instant k, published with ``std``
        (``var``: its analytic variance, for the model-error term)."""
        slot = k % self._n_slots
        self._slot_k[slot] = k
        self._slot_traj[slot] = traj
        self._slot_var[slot] = var
        self._slot_sd[slot] = std
        if self._p_next_k is not None and self._p_next_k > k:
            self._score_new(k, traj, var, std)

    def _score_new(self, k: int, traj, var, std) -> None:
        """A new prediction for instants whose pitch is already known (pitch ahead)."""
        tg = k + self._h_idx
        ps = tg % self._n_slots
        ok = self._pg_k[ps] == tg
        for h in np.flatnonzero(ok).tolist():
            e = np.array([traj[h] - self._pg_y[ps[h]]])
            self._record(k + h, np.array([h]), e, var[h:h + 1], std[h:h + 1],
                         float(self._pg_y[ps[h]]), float(self._pg_r[ps[h]]))

    # ------------------------------------------------------------------ pitch
    def new_pitch_stream(self) -> None:
        """The pitch stamps were re-based: the next sample starts afresh (as after a gap)."""
        self._p_last = None

    def push_pitch(self, stamp_s: float, pitch_rad: float, error_var: float = 0.0) -> int:
        """One measured pitch sample (s, rad, bow-down +), interpolated onto the grid (not
        across gaps > ``max_gap_s``); returns the scores it made.  ``error_var``: the
        measurement's stated error variance, subtracted from the squared errors it scores."""
        cnt = self.counters
        cnt[self._received] += 1
        t, v = float(stamp_s), float(pitch_rad)
        prev = self._p_last
        if not (math.isfinite(t) and math.isfinite(v) and math.isfinite(error_var)) or (
                prev is not None and t <= prev[0]):
            cnt[self._rejected] += 1
            return 0
        self._p_last = (t, v)
        self._r = float(error_var)
        dt = self.dt
        tol = GRID_TOLERANCE_STEPS * dt
        scored = 0
        if prev is None or t - prev[0] > self.max_gap_s:
            k = int(math.ceil(t / dt - GRID_TOLERANCE_STEPS))
            if abs(k * dt - t) <= tol:
                scored += self._score(k, v)
                k += 1
            self._p_next_k = k
            return scored
        t0, v0 = prev
        gap = t - t0
        while self._p_next_k * dt <= t + tol:
            tk = self._p_next_k * dt
            scored += self._score(self._p_next_k, v0 + (v - v0) * ((tk - t0) / gap))
            self._p_next_k += 1
        return scored

    def _score(self, k: int, y: float) -> int:
        """Keep pitch y of grid instant k; score the stored predictions whose target it is."""
        if self.on_grid_pitch is not None:
            self.on_grid_pitch(k, y, self._r)
        ps = k % self._n_slots
        self._pg_k[ps] = k
        self._pg_y[ps] = y
        self._pg_r[ps] = self._r
        src = k - self._h_idx
        slots = src % self._n_slots
        ok = self._slot_k[slots] == src
        if ok.all():  # the usual case: every horizon (hh = all, as a slice)
            hh, ss = slice(None), slots
            e = self._slot_traj[ss, self._h_idx] - y
        elif not ok.any():
            return 0
        else:
            hh = self._h_idx[ok]
            ss = slots[ok]
            e = self._slot_traj[ss, hh] - y
        self._record(k, hh, e, self._slot_var[ss, self._h_idx[hh]],
                     self._slot_sd[ss, self._h_idx[hh]], y, self._r)
        self.counters[self._scored] += 1
        return int(e.size)

    # ---------------------------------------------------------------- folding
    def _record(self, g: int, hh, e, v, sd, y: float, err_var: float = 0.0) -> None:
        """Queue the scores (horizons hh) of target instant g for folding at g + lag
        (``err_var``: the measurement's error variance, taken out of e^2)."""
        e2 = e * e - err_var if err_var else e * e
        if self._fold_next is not None and g < self._fold_next:  # later than pitch_max_lag_s
            self.counters[self._late] += 1
            self._fold_into(self.sums, hh, e2, v, (np.abs(e) <= sd).astype(float), y * y)
            self._update_model_error()
            return
        r = g % self._n_slots
        if self._q_g[r] != g:
            if self._q_g[r] != NO_SLOT and self._q_has[r].any():  # cannot happen (span)
                self._fold_rows([r])
            self._q_g[r] = g
            self._q_y2[r] = y * y
        self._q_e2[r, hh] = e2
        self._q_v[r, hh] = v
        self._q_c[r, hh] = np.abs(e) <= sd
        self._q_has[r, hh] = True

    def _fold_into(self, s: ResidualSums, hh, e2, v, c, y2) -> None:
        d = self._decay
        if isinstance(hh, slice) or hh.size == s.weight.size:  # all horizons: in place
            for a, x in ((s.weight, 1.0), (s.e2, e2), (s.var, v), (s.y2, y2),
                         (s.within_1sigma, c)):
                a *= d
                a += x
            s.count += 1
            return
        s.weight[hh] = s.weight[hh] * d + 1.0
        s.e2[hh] = s.e2[hh] * d + e2
        s.var[hh] = s.var[hh] * d + v
        s.y2[hh] = s.y2[hh] * d + y2
        s.within_1sigma[hh] = s.within_1sigma[hh] * d + c
        s.count[hh] += 1

    def _fold_rows(self, rows, sums: ResidualSums | None = None) -> bool:
        """Fold queued rows (in the given order: increasing target instant) into ``sums``
        (default: the applied sums, and the rows are cleared)."""
        apply = sums is None
        if apply:
            sums = self.sums
        any_ = False
        for r in rows:
            has = self._q_has[r]
            hh = slice(None) if has.all() else np.flatnonzero(has)
            if isinstance(hh, slice) or hh.size:
                self._fold_into(sums, hh, self._q_e2[r, hh], self._q_v[r, hh],
                                self._q_c[r, hh], self._q_y2[r])
                any_ = True
            if apply:
                self._q_has[r] = False
                self._q_g[r] = NO_SLOT
        return any_

    def fold(self, k: int) -> None:
        """Grid sample k: fold the scores of target instants <= k - lag, in order."""
        bound = k - self._pitch_lag
        lo = self._fold_next if self._fold_next is not None else bound
        if bound < lo:
            return
        n_s = self._n_slots
        if bound - lo < n_s:
            rows = [g % n_s for g in range(lo, bound + 1) if self._q_g[g % n_s] == g]
        else:  # after a jump of the grid (long gap)
            sel = np.flatnonzero((self._q_g >= lo) & (self._q_g <= bound))
            rows = sel[np.argsort(self._q_g[sel])].tolist()
        self._fold_next = bound + 1
        if rows and self._fold_rows(rows):
            self._update_model_error()

    def _update_model_error(self) -> None:
        s = self.sums
        lo = 0.0 if self.shrink_floor is None else -np.inf
        if self._model_err_all:
            np.maximum((s.e2 - s.var) / s.weight, lo, out=self.model_err)
            return
        ready = s.count >= self.min_samples
        self._model_err_all = bool(ready.all())
        if ready.any():
            w = np.where(ready, s.weight, 1.0)
            self.model_err = np.where(ready, np.maximum((s.e2 - s.var) / w, lo), 0.0)
            self.model_err_on = True

    # ------------------------------------------------------------------ skill
    def _sums_with_pending(self) -> ResidualSums:
        """The sums including the scores not yet folded into the model-error term."""
        sums = self.sums.copy()
        sel = np.flatnonzero(self._q_g != NO_SLOT)
        if sel.size:
            self._fold_rows(sel[np.argsort(self._q_g[sel])].tolist(), sums)
        return sums

    def skill_at(self, h: int, horizon_s: float) -> HorizonSkill:
        """Online skill of horizon index h (``horizon_s``), pending scores included."""
        s = self.sums
        w, e2, v, y2, c1 = (float(a[h]) for a in (s.weight, s.e2, s.var, s.y2,
                                                  s.within_1sigma))
        n = int(s.count[h])
        sel = np.flatnonzero((self._q_g != NO_SLOT) & self._q_has[:, h])
        d = self._decay
        for r in sel[np.argsort(self._q_g[sel])].tolist():
            w = w * d + 1.0
            e2 = e2 * d + float(self._q_e2[r, h])
            v = v * d + float(self._q_v[r, h])
            y2 = y2 * d + float(self._q_y2[r])
            c1 = c1 * d + float(self._q_c[r, h])
            n += 1
        e2, m = max(e2, 0.0), float(self.model_err[h])  # e2 < 0: the stated error too large
        return HorizonSkill(horizon_s, n,
                            relative_rms_error=math.sqrt(e2 / y2) if n and y2 > 0 else None,
                            rms_error_rad=math.sqrt(e2 / w) if n else None,
                            coverage_1sigma=c1 / w if n else None,
                            model_error_std_rad=math.copysign(math.sqrt(abs(m)), m))

    def online_skill(self, horizons_s: np.ndarray, pending: bool = True) -> OnlineSkill:
        """Running (EW) scores per horizon; NaN where none yet (see the engine's docstring)."""
        s = self._sums_with_pending() if pending else self.sums
        n, e2, m = s.count, np.maximum(s.e2, 0.0), self.model_err
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(n > 0, s.weight, np.nan)
            rel = np.sqrt(e2 / np.where(s.y2 > 0, s.y2, np.nan))
            return OnlineSkill(horizons_s.tolist(),
                               relative_rms_error=np.where(n > 0, rel, np.nan).tolist(),
                               rms_error_rad=np.sqrt(e2 / w).tolist(),
                               stated_std_rad=np.sqrt(s.var / w).tolist(),
                               coverage_1sigma=(s.within_1sigma / w).tolist(),
                               model_error_std_rad=(np.sign(m) * np.sqrt(np.abs(m))).tolist(),
                               samples=n.tolist())
