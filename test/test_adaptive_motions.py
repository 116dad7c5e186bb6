"""engine/adaptive_motions.py: method ``adaptive`` corrects the heave from the measured CG
heave as it corrects the pitch from the measured pitch.

A sea trial of a ship whose heave RAO is the model's x 0.85 e^{0.2 i} (pitch matched), SS6,
20 kn head seas, 5 cm probe noise, an MRU 5 accelerometer on /ship/imu; the heave measured
from its specific force (sensor/ship_heave.py, settled after 266 s) fed as ``evaluate`` feeds
it.  Without the measured heave nothing changes (bit for bit); with it the wrong RAO is
learnt away, the pitch untouched, and live = replay.
"""

import numpy as np
import pytest
from engine_fixtures import ScaledHeave, feed_as_the_node, measured_heave, run_trial

from ship_motion_predictor.app.evaluation import heave_score
from ship_motion_predictor.app.ship_record import ShipRecord
from ship_motion_predictor.engine.adaptive_regressors import motion_bank, reference_omega
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.setup import EngineSetup, make_engine
from ship_motion_predictor.nodes.predictor_messages import adaptive_values
from ship_motion_predictor.physics.kernel import heave_kernel, pitch_kernel
from ship_motion_predictor.physics.transfer_function import forrestal
from ship_motion_predictor.physics.wave_spectrum import SEA_STATES
from ship_motion_predictor.sim.mru import MRU5_BIAS_M_S2, MRU5_NOISE_DENSITY
from ship_motion_predictor.sim.simulator import TrialConfig, simulate

GAIN = 0.85 * np.exp(0.2j)
SCORE_FROM_S = 600.0


@pytest.fixture(scope="module")
def trial():
    hs, tp = SEA_STATES[6]
    return simulate(TrialConfig(hs_m=hs, tp_s=tp, noise_m=0.05, duration_s=900.0, seed=21,
                                imu_accel_noise_density=MRU5_NOISE_DENSITY,
                                imu_accel_bias_m_s2=MRU5_BIAS_M_S2),
                    tf=ScaledHeave(forrestal(), GAIN))


def _engine(trial, method="adaptive"):
    setup = EngineSetup(transfer_function=forrestal(), speed_m_s=trial.config.speed_m_s,
                        heading_rad=trial.config.heading_rad, probe_x_m=trial.sea.probe_x_m,
                        config=StreamingConfig(method=method))
    return make_engine(setup.resolved())


def _run(trial, measured: bool, method="adaptive"):
    return run_trial(_engine(trial, method), trial,
                     measured_heave(trial) if measured else ShipRecord())


@pytest.fixture(scope="module")
def runs(trial):
    return {"without": _run(trial, False), "with": _run(trial, True),
            "hybrid": _run(trial, True, "hybrid")}


def _heave(preds):
    z = np.array([p.heave_trajectory_m if p.valid else np.full(p.horizons_s.size, np.nan)
                  for p in preds])
    zs = np.array([p.heave_trajectory_std_m if p.valid else np.full(p.horizons_s.size, np.nan)
                   for p in preds])
    return z, zs


def _score(trial, run, hs=(0.0, 3.0, 6.0, 9.0)):
    (stamps, _, _, valid), preds, engine = run
    z, zs = _heave(preds)
    return heave_score(stamps, z, valid, list(hs), trial.t_s, trial["heave"], engine.config,
                       float(trial.t_s[0]), zs, score_from_s=SCORE_FROM_S)


def test_without_measured_heave_the_heave_is_the_hybrids_bit_for_bit(runs):
    """No measured heave: adaptive's heave and heave std are those of the uncorrected
    prediction (the hybrid's, with the analytic std) to the last bit; the heave correction
    never becomes active."""
    _, p0, e0 = runs["without"]
    _, ph, _ = runs["hybrid"]
    z0, s0 = _heave(p0)
    n = 0
    for a, b in zip(p0, ph):
        if a.valid:
            np.testing.assert_array_equal(a.heave_trajectory_m, b.heave_trajectory_m)
            np.testing.assert_array_equal(a.heave_trajectory_std_m,
                                          np.sqrt(a.analytic_error.heave_var))
            n += 1
    assert n > 8000
    hc = e0.corrections.heave
    assert hc is not None and not hc.state.active.any() and hc.state.updates.sum() == 0


def test_pitch_is_bit_identical_with_and_without_measured_heave(runs):
    (s0, tr0, sd0, v0), _, e0 = runs["without"]
    (s1, tr1, sd1, v1), _, e1 = runs["with"]
    for a, b in ((s0, s1), (tr0, tr1), (sd0, sd1), (v0, v1)):
        np.testing.assert_array_equal(a, b)
    assert e1.corrections.heave.state.active.all()  # while the heave correction is in use


def test_a_wrong_heave_rao_is_learnt_away(trial, runs):
    """The uncorrected heave is 30-35 % off at 3-6 s with the wrong RAO; corrected from the
    measured heave (learnt from 266 s on, scored from 600 s) it is at most 0.6 x that, at
    every horizon, and its std is never too narrow for the true heave (below the sensor's
    own 3.8 cm error, at 0-3 s, it is the floor: wide)."""
    r0, r1 = _score(trial, runs["without"]), _score(trial, runs["with"])
    e0, e1 = np.array(r0["heave_relative_rms_error"]), np.array(r1["heave_relative_rms_error"])
    assert np.all(e0[1:3] > 0.25), e0
    assert np.all(e1 <= 0.6 * e0), (e0, e1)
    assert e1[1] < 0.15, e1
    c1, c2 = np.array(r1["heave_coverage_1sigma"]), np.array(r1["heave_coverage_2sigma"])
    assert np.all(c1 > 0.6) and np.all(c2 > 0.9), (c1, c2)


def test_live_sample_by_sample_equals_replay(trial, runs):
    """The node's order (per IMU sample: pitch, then ImuHeave's heave) gives adaptive's
    corrected heave and its std of the offline replay bit for bit."""
    engine = _engine(trial)
    preds = feed_as_the_node(engine, trial)
    _, offline, e1 = runs["with"]
    assert len(preds) == len(offline)
    za, sa = _heave(preds)
    zb, sb = _heave(offline)
    np.testing.assert_array_equal(za, zb)
    np.testing.assert_array_equal(sa, sb)
    assert engine.corrections.heave.state.active.all()


def test_heave_filters_are_blind_to_a_ramp_and_scale_with_the_resonance():
    """The heave history filters pass no constant or ramp (a slow sensor error), the pitch
    ones no constant; the heave reference frequency (peak of |T| w_e^2) lies near the pitch
    RAO's peak, not at w_e = 0 where heave's |T| peaks."""
    t = np.arange(120) * 0.1
    for degree, drift in ((0, np.ones_like(t)), (1, 0.3 - 2.0 * t)):
        G = motion_bank([0.4, 0.6], 3.0, t.size, 0.1, degree)
        assert np.max(np.abs(G @ drift)) < 1e-9 * np.max(np.abs(G))
    assert np.max(np.abs(motion_bank([0.4], 3.0, t.size, 0.1, 0) @ t)) > 1.0
    tf = forrestal()
    kp = pitch_kernel(tf, 10.29, 0.0, tf.default_probe_x_m())
    kz = heave_kernel(tf, 10.29, 0.0, tf.default_probe_x_m())
    assert kz.omega_e[np.argmax(np.abs(kz.transfer))] < 0.2
    assert 0.7 < reference_omega(kz) / reference_omega(kp) < 1.2


def test_diagnostics_report_the_heave_correction(runs):
    st0, st1 = runs["without"][2].status(), runs["with"][2].status()
    assert st0.adaptive_heave.state == "prior" and st0.adaptive_heave.active_horizons == 0
    assert st1.adaptive_heave.state == "adapted" and st1.adaptive_heave.skill_vs_prior < 0.8
    values = adaptive_values(st1.adaptive, st1.adaptive_heave)
    assert values["adaptive_heave_state"] == "adapted"
    assert 0.0 < values["adaptive_heave_rms_error_m"] < 0.1
    assert values["adaptive_state"] == st1.adaptive.state
