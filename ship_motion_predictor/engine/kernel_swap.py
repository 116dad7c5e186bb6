"""A new kernel for new conditions (speed, heading), built off the data path on the engine's
schedule: the job is taken at grid sample k and swapped in before grid sample
k + ``KERNEL_DELAY_S`` / dt, whichever runner computed it, so live, replay and offline runs
swap at the same sample.

The job samples K_theta and K_z for the new (V, beta) (Eqs. 27-34), cuts their weight matrices
(Eqs. 35-39, :func:`~.plan.build_plan`), derives them with the wave model and record
statistics of the snapshot, and computes the adaptive correction's regressor kernels; the data
path only swaps references.  If a refit or new statistics came in between, the swap waits for
a second job that derives the built plan again (``background_delay_s`` later).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..physics.kernel import shared_phasors
from .config import StreamingConfig
from .plan import Derived, Plan, RecordStatistics, build_plan, derive
from .ship_conditions import Conditions

#: share of the adaptive correction's evidence kept when the kernel changes (speed, heading):
#: the correction is relative to the transfer function, so much of it still holds
ADAPTIVE_CARRY = 0.5
#: the same for a kernel swap (new measured conditions, one threshold away: most of the
#: correction still holds; a manoeuvre's dozen swaps keep 0.9^12 ~ 0.3 of it)
SWAP_CARRY = 0.9
KERNEL_DELAY_S = 5.0  #: from the request to the swap (a build takes ~2 s of a core)
#: share of the online residual statistics' weight kept at a swap: the scores of the old
#: kernel describe the new one less, so the new errors move the std and the trust horizon
#: four times faster than in steady running (the model-error estimate itself is kept)
RESIDUAL_CARRY = 0.25
#: after a swap the wave model's refits and the record statistics use the record since the
#: swap (the encounter spectrum changed with the conditions), at least this much of it
RECORD_AFTER_SWAP_S = 120.0


@dataclass
class KernelJob:
    """What a kernel build needs (a snapshot: the job is a pure function of it)."""

    conditions: Conditions
    kernels_for: Callable  #: Conditions -> (K_theta, K_z or None)
    config: StreamingConfig
    n_fine: int
    model: object  #: the wave model of the snapshot (None: kernel method)
    stats: RecordStatistics | None
    adaptive_matrices: Callable | None  #: (K_theta, K_z) -> the adaptive corrections' matrices
    built: KernelSwap | None = None  #: given: only derive its plan again (see the engine)


@dataclass
class KernelSwap:
    """A built kernel, or why not (``error``)."""

    conditions: Conditions
    plan: Plan | None = None
    derived: Derived | None = None
    adaptive: object = None
    error: str | None = None


def run_kernel_job(job: KernelJob) -> KernelSwap:
    """Build the plan (and derived matrices, adaptive regressors) for ``job.conditions``."""
    try:
        if job.built is not None:  # built before; derived again for a newer model/statistics
            plan, mats = job.built.plan, job.built.adaptive
        else:
            kernel, heave = job.kernels_for(job.conditions)
            with shared_phasors():  # K_theta, K_z and the adaptive kernels on one grid
                plan = build_plan(kernel, job.config, job.n_fine, heave)
                mats = (job.adaptive_matrices(kernel, heave)
                        if job.adaptive_matrices is not None else None)
        derived = (derive(plan, job.model, job.stats, job.config)
                   if job.stats is not None else None)
    except (ValueError, ArithmeticError) as exc:
        return KernelSwap(job.conditions, error=f"{type(exc).__name__}: {exc}")
    return KernelSwap(job.conditions, plan, derived, mats)
