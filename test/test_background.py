"""Background work: runner-independent numbers, results applied exactly D grid samples later."""

import numpy as np
import pytest
from engine_fixtures import _run_with_pitch, _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor


@pytest.fixture(scope="module")
def kernel():
    return forrestal_kernel()


def test_threaded_runner_gives_bit_identical_predictions(kernel):
    """Heavy work in a worker thread, applied at the same grid sample k + D: the same bits as
    running it synchronously, whether the worker is ahead or has to be waited for."""
    from ship_motion_predictor.engine.background import SynchronousRunner, ThreadedRunner
    t, eta, pitch = _sea(420.0, seed=18)
    cfg = StreamingConfig(method="hybrid", residual_min_samples=50)
    ref = StreamingPredictor(kernel, cfg, runner=SynchronousRunner())
    tr0, sd0 = _run_with_pitch(ref, t, eta, pitch)
    assert ref.counters["background_jobs"] > 20 and ref.forecaster.refits > 15
    assert ref.residuals.model_err_on
    for hold in (False, True):
        runner = ThreadedRunner(hold=hold)
        eng = StreamingPredictor(kernel, cfg, runner=runner)
        tr1, sd1 = _run_with_pitch(eng, t, eta, pitch)
        runner.shutdown()
        np.testing.assert_array_equal(tr1, tr0)
        np.testing.assert_array_equal(sd1, sd0)
        assert eng.counters == ref.counters | {"background_waits":
                                               eng.counters["background_waits"]}
        assert eng.online_skill() == ref.online_skill()
    # a runner whose jobs only start when their result is needed: every apply waits
    runner = ThreadedRunner(hold=True)
    eng = StreamingPredictor(kernel, cfg, runner=runner)
    for ti, ei in zip(t, eta):
        eng.push(ti, ei)  # never released
    runner.shutdown()
    assert (eng.counters["background_waits"]
            == eng.counters["background_jobs"] - len(eng.schedule.pending))
    assert ref.counters["background_waits"] == 0


def test_background_results_applied_exactly_d_grid_samples_later(kernel):
    from ship_motion_predictor.engine.background import SynchronousRunner
    t, eta, _ = _sea(200.0, seed=19)
    submitted = []

    class Recording(SynchronousRunner):
        def submit(self, fn, job):
            submitted.append((eng.schedule.seq, job.fit is not None, job.stats_n > 0,
                              job.spike_n > 0))
            return super().submit(fn, job)

    cfg = StreamingConfig(method="hybrid", background_delay_s=1.5)
    eng = StreamingPredictor(kernel, cfg, runner=Recording())
    assert eng.schedule.delay == 15
    installed, stats_at, spike_at = [], [], []
    for ti, ei in zip(t, eta):
        refits, sv, ref = eng.forecaster.refits, eng.stats_version, eng.gate.spike.reference
        eng.push(ti, ei)
        if eng.forecaster.refits != refits:
            installed.append(eng.schedule.seq)
        if eng.stats_version != sv:
            stats_at.append(eng.schedule.seq)
        if eng.gate.spike.reference is not ref:
            spike_at.append(eng.schedule.seq)
    fits = [s for s, f, _, _ in submitted if f]
    assert installed[0] == 360 and stats_at[0] == 360  # the first fit/statistics: inline
    assert fits == [360 + 200 * i for i in range(1, len(fits) + 1)]
    assert installed[1:] == [s + 15 for s in fits if s + 15 <= eng.schedule.seq]
    seq = eng.schedule.seq
    assert stats_at[1:] == [s + 15 for s, _, st, _ in submitted if st and s + 15 <= seq]
    assert spike_at == [s + 15 for s, _, _, sp in submitted if sp and s + 15 <= eng.schedule.seq]
    assert spike_at[0] == 300 + 15  # spike_min_s of clean data, then D
    # the derived matrices came with the jobs: computed inline only for the first model
    assert eng.counters["inline_derivations"] == 1
