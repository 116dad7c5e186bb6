"""The engine's adaptive corrections (method ``adaptive``): pitch from the measured pitch and,
with a heave kernel K_z from a transfer function, heave from the measured CG heave.

Both are :class:`~.adaptive.AdaptiveCorrection` (the same learning, skill gate, fall-back
and std from their own errors), stepped at every grid sample with the same probe window and
wave forecast; a correction given no measurements never becomes active, so its prediction and
std are the prior's to the last bit.
"""

from __future__ import annotations

import numpy as np

from .adaptive import AdaptiveCorrection
from .kernel_swap import ADAPTIVE_CARRY
from .plan import Plan


class AdaptiveMotions:
    """The pitch correction (:attr:`pitch`) and the heave one (:attr:`heave`, or None)."""

    def __init__(self, dt: float, n_taps: int, n_h: int, n_fine: int, config, runner):
        self.sizes = (dt, n_taps, n_h, n_fine)
        self.config, self.runner = config, runner
        self.pitch: AdaptiveCorrection | None = None
        self.heave: AdaptiveCorrection | None = None
        self._kz = None  # the heave kernel of :attr:`heave`

    def _new(self, kernel, motion: str) -> AdaptiveCorrection:
        return AdaptiveCorrection(kernel, *self.sizes, self.config, self.runner, motion)

    @staticmethod
    def _heave_kernel(plan: Plan):
        k = plan.heave.kernel if plan.heave is not None else None
        return k if hasattr(k, "transfer") else None

    def set(self, plan: Plan, kernel_changed: bool = False) -> None:
        """The corrections of ``plan``: new, or kept (with ``ADAPTIVE_CARRY`` of the evidence
        for a new kernel); none for the methods other than ``adaptive``."""
        if plan.method != "adaptive":
            self.pitch = self.heave = self._kz = None
            return
        if self.pitch is None:
            if not hasattr(plan.kernel, "transfer"):
                raise ValueError("method 'adaptive' needs a kernel from a transfer function")
            self.pitch = self._new(plan.kernel, "pitch")
        elif kernel_changed:
            self.pitch.reconfigure(plan.kernel, ADAPTIVE_CARRY)
        kz = self._heave_kernel(plan)
        self._set_heave(kz, ADAPTIVE_CARRY if kernel_changed or kz is not self._kz else None)

    def _set_heave(self, kernel, carry: float | None, matrices=None) -> None:
        if kernel is None:
            self.heave = None
        elif self.heave is None:
            self.heave = self._new(kernel, "heave")
        elif carry is not None:
            self.heave.reconfigure(kernel, carry, matrices)
        self._kz = kernel

    def matrices(self, kernel, heave_kernel) -> tuple:
        """The regressor matrices of both corrections for new kernels (pure: a background
        job computes them for a kernel swap)."""
        h = self.heave
        return (self.pitch.kernel_matrices(kernel),
                h.kernel_matrices(heave_kernel) if h is not None and hasattr(
                    heave_kernel, "transfer") else None)

    def swap(self, plan: Plan, carry: float, matrices) -> None:
        """A kernel swap: the new plan's kernels with ``matrices`` (:meth:`matrices`)."""
        if self.pitch is None:
            return
        self.pitch.reconfigure(plan.kernel, carry, matrices[0])
        kz = self._heave_kernel(plan)
        self._set_heave(kz, carry, matrices[1] if kz is not None else None)

    def each(self):
        return [a for a in (self.pitch, self.heave) if a is not None]

    def reset_stream(self) -> None:
        for a in self.each():
            a.reset_stream()  # what it learnt stays

    def use_runner(self, runner) -> None:
        self.runner = runner
        for a in self.each():
            a.runner = runner

    def adopt(self, previous: AdaptiveMotions, carry: float) -> None:
        """Take over what ``previous``'s corrections learnt (:meth:`AdaptiveCorrection.adopt`)."""
        for mine, theirs in ((self.pitch, previous.pitch), (self.heave, previous.heave)):
            if mine is not None and theirs is not None:
                mine.adopt(theirs, carry)

    def push_heave(self, k: int, heave_m: float, error_var_m2: float) -> None:
        """The measured CG heave of grid instant k (m up) and its stated error variance."""
        if self.heave is not None:
            self.heave.push_pitch(k, heave_m, error_var_m2)

    def step(self, k: int, window, forecaster, traj, z, d, res) -> tuple:
        """Grid sample k: both corrections on the prior (hybrid) pitch ``traj`` and heave
        ``z`` (None: none); stored for scoring in ``res`` (:class:`~.motion_residuals.
        MotionResiduals`).  Returns (pitch, its std, heave, its std)."""
        forecast = forecaster.model.gain @ forecaster.x
        prior_std = res.published_std(d.var, d.std)
        out = self.pitch.step(k, window, forecast, traj, prior_std)
        std = out.std if out.std is not None else prior_std
        res.store(k, out.trajectory, d.var, std)
        if z is None:
            return out.trajectory, std, None, None
        if self.heave is None:
            return out.trajectory, std, z, res.keep_heave(k, z, d)
        hv = res.heave
        var_z = d.error.heave_var
        prior_z = hv.published_std(var_z, d.heave_std)
        oz = self.heave.step(k, window, forecast, np.asarray(z, float), prior_z)
        std_z = oz.std if oz.std is not None else prior_z
        hv.store(k, oz.trajectory, var_z, std_z)
        return out.trajectory, std, oz.trajectory, std_z
