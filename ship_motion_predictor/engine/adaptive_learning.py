"""The learning half of :mod:`.adaptive`: a pure function of a snapshot, run as a background job.

Per target (theta_m(g), the x_c, prior p_c and corrections stored when horizon c predicted g):
shadow error e_s = theta_m - p_c - x_c' beta_c (the correction as computed then), prior error
e_p = theta_m - p_c.  A target with |e_s| > ``outlier_sigma`` robust stds is left out of the
model (unless such targets are frequent, EW share > ``change_rate``: then it is a change); the
others enter with the Huber weight w = min(1, ``huber_sigma`` sigma / |e_s|):

  A_c <- l A_c + w x x',  b_c <- l b_c + w x e_p,  n_c <- l n_c + w,

then beta_c = (A_c + diag(A_c)(rho + n_0 e^{-u_c dt / prior_memory_s} / n_c))^-1 b_c (u_c the
targets so far): beta = 0, the prior, until data outweigh it.  Every target enters the skill
sums (errors clipped at the outlier bound).  Horizon c is used once EW[e_s^2] < enter^2
EW[e_p^2] over both ``skill_s`` and ``skill_fast_s`` and falls back to the prior when, over
``skill_fast_s``, EW[e_s^2] > leave^2 EW[e_p^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

LEARN_COUNTS = ("updates", "targets_rejected", "fallbacks")


@dataclass
class LearnSettings:
    """The numbers :func:`learn` needs (from :class:`~.adaptive.AdaptiveConfig`)."""

    dt: float
    lam: float  #: forgetting factor of A, b, n per target
    lam_s: float  #: forgetting factor of the skill sums per target
    lam_f: float  #: the same, short memory (the fall-back decision)
    lam_r: float  #: the same for the share of outliers
    change_rate: float  #: a larger share of outliers is a change: taken, not rejected
    n_r: int  #: columns r (the reduced model, without pitch histories)
    prior_samples: float
    prior_memory_s: float
    ridge: float
    huber_sigma: float
    outlier_sigma: float
    min_samples: int
    enter_skill: float
    leave_skill: float


def _row(i: int, doc: str) -> property:
    return property(lambda self: self.rows[i], doc=doc)


@dataclass(frozen=True)
class SkillSums:
    """EW sums per coarse horizon, the rows of one (9, n_c) array updated together per target
    (errors clipped at the outlier bound): six with the ``skill_s`` memory, three with
    ``skill_fast_s``."""

    rows: np.ndarray  #: (9, n_c)

    weight = _row(0, "EW weight (skill_s)")
    shadow_e2 = _row(1, "EW e_s^2, the shadow error of the correction, rad^2")
    prior_e2 = _row(2, "EW e_p^2, the prior's error, rad^2")
    published_e2 = _row(3, "EW error^2 of the published prediction, rad^2")
    pitch2 = _row(4, "EW theta_m^2, rad^2")
    correction2 = _row(5, "EW correction^2, rad^2")
    fast_weight = _row(6, "EW weight (skill_fast_s)")
    fast_shadow_e2 = _row(7, "EW e_s^2 (skill_fast_s), rad^2")
    fast_prior_e2 = _row(8, "EW e_p^2 (skill_fast_s), rad^2")

    @classmethod
    def empty(cls, n_c: int) -> SkillSums:
        return cls(np.zeros((9, n_c)))

    def copy(self) -> SkillSums:
        return SkillSums(self.rows.copy())


class LearnTarget(NamedTuple):
    """The measured pitch of one instant g and what the horizons c that predicted g stored."""

    pitch_rad: float  #: theta_m(g)
    horizons: np.ndarray  #: indices c
    x: np.ndarray  #: (n, p) regressors
    prior: np.ndarray  #: (n,) prior p_c
    correction: np.ndarray  #: (n,) the correction as computed then (shadow)
    published: np.ndarray  #: (n,) the correction published


@dataclass
class LearnState:
    """What the learning owns; replaced as a whole when a job's result is installed."""

    A: np.ndarray  #: (n_c, p, p) forgotten sum of w x x'
    b: np.ndarray  #: (n_c, p) forgotten sum of w x e_p
    n: np.ndarray  #: (n_c,) effective samples
    beta: np.ndarray  #: (n_c, p)
    beta_r: np.ndarray  #: (n_c, p), on the r columns alone
    skill: SkillSums  #: the skill sums
    updates: np.ndarray  #: (n_c,) targets taken (ages the prior)
    rate: np.ndarray  #: (n_c,) EW share of targets beyond the outlier bound
    active: np.ndarray  #: (n_c,) bool, correction used
    counts: dict = field(default_factory=lambda: dict.fromkeys(LEARN_COUNTS, 0))
    bound: np.ndarray = None  #: (n_c,) |correction| limit: 3 x the rms measured pitch
    rms: np.ndarray = None  #: (n_c,) rms shadow error, skill_fast_s memory (the std where active)
    solved: LearnSettings | None = None  #: beta is :func:`learn`'s of these sums with these

    def __post_init__(self):
        sk = self.skill
        w = np.maximum(sk.weight, 1e-300)
        self.bound = np.where(sk.weight > 0, 3.0 * np.sqrt(sk.pitch2 / w), np.inf)
        self.rms = np.sqrt(sk.fast_shadow_e2 / np.maximum(sk.fast_weight, 1e-300))
        # what each grid sample reads, derived once per installed state
        self.neg_bound, self.rms2 = -self.bound, self.rms**2
        self.any_active, self.all_active = bool(self.active.any()), bool(self.active.all())

    @classmethod
    def empty(cls, n_c: int, p: int) -> LearnState:
        z = np.zeros
        return cls(z((n_c, p, p)), z((n_c, p)), z(n_c), z((n_c, p)), z((n_c, p)),
                   SkillSums.empty(n_c),
                   z(n_c, np.int64), z(n_c), z(n_c, bool))

    def scaled(self, carry: float) -> LearnState:
        """The sums x ``carry`` (a reconfiguration keeps part of what was learnt)."""
        return replace(self, A=self.A * carry, b=self.b * carry, n=self.n * carry,
                       active=np.zeros_like(self.active), skill=SkillSums(self.skill.rows * 0.0),
                       updates=np.zeros_like(self.updates), rate=np.zeros_like(self.rate),
                       counts=dict(self.counts), solved=None)


@dataclass
class LearnJob:
    """A snapshot: the installed state and the targets stored since, in order."""

    state: LearnState
    targets: list[LearnTarget]
    settings: LearnSettings


def learn(job: LearnJob) -> LearnState:
    """Fold the targets into a copy of the state, then solve for beta (pure).

    The skill sums, outlier shares and states go target by target (each target's outlier
    bound depends on the sums before it); A, b, n, which nothing in that loop reads, are
    folded afterwards in the same order.  No targets on a state solved with these settings:
    that state (the same sums, so the same beta).
    """
    st, c = job.state, job.settings
    if not job.targets and st.solved == c:
        return st  # nothing to fold: the same sums, so the same beta
    A, b, n, sk = st.A.copy(), st.b.copy(), st.n.copy(), st.skill.copy()
    updates, rate, active = st.updates.copy(), st.rate.copy(), st.active.copy()
    counts = dict(st.counts)
    n_c = n.size
    S = sk.rows  # all nine rows at once (SkillSums)
    lam_rows = np.array([c.lam_s] * 6 + [c.lam_f] * 3)[:, None]
    pre = _full_rows([t for t in job.targets if t.horizons.size == n_c], n_c)
    i = 0  # the next full target's index in pre
    folds = []  # (horizons fitted or None for all, Huber weights, x, e_p), in target order
    u_min = int(updates.min())  # the fewest updates of a horizon (then all warm, or ready)
    lam_r, huber, enter2, leave2 = c.lam_r, c.huber_sigma, c.enter_skill**2, c.leave_skill**2
    for y, sel, x, prior, shadow, pub in job.targets:
        if sel.size != n_c:  # some horizons: as written, by index
            folds.append(_fold_skill_some(c, S, lam_rows, updates, rate, active, counts,
                                          y, sel, x, prior, shadow, pub))
            u_min = int(updates.min())
            continue
        e_p, e_s, abs_e, sq, new = (a[i] for a in pre)
        i += 1
        scale = S[1] / np.maximum(S[0], 1e-300)
        if u_min < 50:  # not all warm
            scale = np.where(updates >= 50, scale, np.inf)
        np.sqrt(scale, out=scale)
        lim = c.outlier_sigma * scale
        over = abs_e > lim
        rate *= lam_r
        rate += (1.0 - lam_r) * over
        out = over & (rate < c.change_rate)  # frequent exceedances: a change, taken
        n_out = np.count_nonzero(out)
        counts["targets_rejected"] += n_out
        # every target enters the skill sums, its errors clipped at the outlier bound (a
        # lasting change then shows), only the others the model (Huber weighted)
        np.minimum(sq, lim**2, out=new[1:4])
        new[7:9] = new[1:3]
        S *= lam_rows
        S += new
        if n_out == 0:
            w = np.minimum(1.0, huber * scale / np.maximum(abs_e, 1e-300))
            folds.append((None, w, x, e_p))
        elif n_out < n_c:
            keep = ~out
            x, e_p, ae, sc = x[keep], e_p[keep], abs_e[keep], scale[keep]
            w = np.minimum(1.0, huber * sc / np.maximum(ae, 1e-300))
            folds.append((np.flatnonzero(keep), w, x, e_p))
        updates += 1
        u_min += 1
        was = active
        slow = S[1] / np.maximum(S[2], 1e-300)
        fast = S[7] / np.maximum(S[8], 1e-300)
        now = np.where(was, fast < leave2, np.maximum(slow, fast) < enter2)
        if u_min < c.min_samples:  # not all ready
            now &= updates >= c.min_samples
        counts["fallbacks"] += np.count_nonzero(was > now)  # was & ~now
        active = now
    _fold_model(c.lam, A, b, n, folds)
    counts["updates"] += sum(f is not None for f in folds)
    prior = c.prior_samples * np.exp(-updates * c.dt / c.prior_memory_s)
    beta, beta_r = solve(A, b, n, prior, c.ridge, c.n_r)
    return LearnState(A, b, n, beta, beta_r, sk, updates, rate, active, counts, solved=c)


def _full_rows(targets: list[LearnTarget], n_c: int) -> tuple:
    """What :func:`learn` needs of the all-horizon targets before their sequential part,
    stacked (row i: target i): e_p, e_s, |e_s|, (e_s^2, e_p^2, e_pub^2) and the new skill
    rows (1, -, -, -, theta_m^2, shadow^2, 1, -, -; '-' filled in per target)."""
    y = np.array([t.pitch_rad for t in targets]).reshape(-1, 1)
    e_p = y - np.array([t.prior for t in targets]).reshape(-1, n_c)
    e_s = e_p - np.array([t.correction for t in targets]).reshape(-1, n_c)
    e_pub = e_p - np.array([t.published for t in targets]).reshape(-1, n_c)
    new = np.ones((y.shape[0], 9, n_c))
    new[:, 4] = y * y
    np.square(np.array([t.correction for t in targets]).reshape(-1, n_c), out=new[:, 5])
    return e_p, e_s, np.abs(e_s), np.square(np.stack([e_s, e_p, e_pub], axis=1)), new


def _fold_skill_some(c: LearnSettings, S, lam_rows, updates, rate, active, counts, y, sel, x,
                     prior, shadow, pub):
    """:func:`learn`'s target step for the horizons ``sel`` only (in place); returns its
    model fold (None: no horizon fitted)."""
    e_p = y - prior
    e_s, e_pub = e_p - shadow, e_p - pub
    warm = updates[sel] >= 50
    scale = np.sqrt(np.where(warm, S[1, sel] / np.maximum(S[0, sel], 1e-300), np.inf))
    lim = c.outlier_sigma * scale
    over = np.abs(e_s) > lim
    rate[sel] = c.lam_r * rate[sel] + (1.0 - c.lam_r) * over
    out = over & (rate[sel] < c.change_rate)
    counts["targets_rejected"] += int(out.sum())
    e2 = np.minimum(np.array([e_s, e_p, e_pub]) ** 2, lim**2)
    S[:, sel] = lam_rows * S[:, sel] + np.array(
        [np.ones(sel.size), *e2, np.full(sel.size, y * y), shadow**2, np.ones(sel.size),
         e2[0], e2[1]])
    fit = sel[~out]
    fold = None
    if fit.size:
        x, e_p, e_s, sc = x[~out], e_p[~out], e_s[~out], scale[~out]
        w = np.minimum(1.0, c.huber_sigma * sc / np.maximum(np.abs(e_s), 1e-300))
        fold = (fit, w, x, e_p)
    updates[sel] += 1
    was = active[sel]
    slow = S[1, sel] / np.maximum(S[2, sel], 1e-300)
    fast = S[7, sel] / np.maximum(S[8, sel], 1e-300)
    now = (updates[sel] >= c.min_samples) & np.where(
        was, fast < c.leave_skill**2, np.maximum(slow, fast) < c.enter_skill**2)
    counts["fallbacks"] += int(np.sum(was & ~now))
    active[sel] = now
    return fold


def _fold_model(lam: float, A, b, n, folds) -> None:
    """A <- l A + w x x', b <- l b + w x e_p, n <- l n + w per fold, in order (in place); the
    outer products of the all-horizon folds into one reused buffer."""
    buf = np.empty_like(A)
    for f in folds:
        if f is None:
            continue
        fit, w, x, e_p = f
        wx = w[:, None] * x
        if fit is None:
            np.multiply(wx[:, :, None], x[:, None, :], out=buf)
            A *= lam
            A += buf
            b *= lam
            b += e_p[:, None] * wx
            n *= lam
            n += w
        else:
            A[fit] = lam * A[fit] + wx[:, :, None] * x[:, None, :]
            b[fit] = lam * b[fit] + e_p[:, None] * wx
            n[fit] = lam * n[fit] + w


def solve(A, b, n, prior_weight, ridge: float, n_r: int) -> tuple[np.ndarray, np.ndarray]:
    """beta on all columns and on the first n_r alone: (A + diag(A) shrink)^-1 b per horizon."""
    d = np.diagonal(A, axis1=1, axis2=2)
    shrink = ridge + prior_weight / np.maximum(n, 1e-12)
    out = []
    for k in (A.shape[1], n_r):  # the leading k columns
        M = A[:, :k, :k].copy()
        i = np.arange(k)
        M[:, i, i] += d[:, :k] * shrink[:, None] + 1e-300  # + diag(lam)
        beta = np.zeros(b.shape)
        beta[:, :k] = np.linalg.solve(M, b[:, :k, None])[:, :, 0]
        out.append(np.where(np.isfinite(beta), beta, 0.0))
    return out[0], out[1]


def settings_from(config, dt: float, n_r: int) -> LearnSettings:
    """:class:`LearnSettings` of an :class:`~.adaptive.AdaptiveConfig` on grid step dt."""
    c = config
    return LearnSettings(dt, math.exp(-dt / c.forgetting_s), math.exp(-dt / c.skill_s),
                         math.exp(-dt / c.skill_fast_s), math.exp(-dt / c.outlier_rate_s),
                         c.change_rate, n_r, c.prior_samples, c.prior_memory_s, c.ridge,
                         c.huber_sigma, c.outlier_sigma, c.min_samples, c.enter_skill,
                         c.leave_skill)
