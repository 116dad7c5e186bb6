"""Shared by the engine tests: a random-phase sea at the probe, the kernel, feeding helpers."""

import numpy as np

from ship_motion_predictor.app.evaluation import run_stream
from ship_motion_predictor.app.ship_record import ShipRecord
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.encounter_frequency import (
    encounter_frequency,
    transport_wavenumber,
)
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.units import knots_to_m_s
from ship_motion_predictor.sensor.ship_heave import ImuHeave, settled_heave

DT = 0.1


class ScaledPitch(tfm.TransferFunction):
    """A ship whose pitch RAO is ``base``'s x ``gain`` (complex), heave unchanged."""

    def __init__(self, base, gain):
        self.base, self.gain, self.name = base, gain, "scaled"
        self.length_m, self.omega_range = base.length_m, base.omega_range

    def response(self, omega, speed_m_s, heading_rad):
        h, p = self.base.response(omega, speed_m_s, heading_rad)
        return h, self.gain * p


class ScaledHeave(ScaledPitch):
    """A ship whose heave RAO is ``base``'s x ``gain`` (complex), pitch unchanged."""

    def response(self, omega, speed_m_s, heading_rad):
        h, p = self.base.response(omega, speed_m_s, heading_rad)
        return self.gain * h, p


def forrestal_kernel():
    """K(t) of the built-in carrier at 20 kn in head seas, probe at L/2 + 15.24 m."""
    tf = tfm.forrestal()
    return pitch_kernel(tf, knots_to_m_s(20.0), 0.0, tf.default_probe_x_m())


def _sea(duration, seed=0, hs=5.0, tp=12.0):
    """Random-phase long-crested head sea at the probe (Bretschneider), 20 kn, on DT."""
    rng = np.random.default_rng(seed)
    tf = tfm.forrestal()
    v = knots_to_m_s(20.0)
    w = np.sort(rng.uniform(0.2, 2.5, 300))
    wp = 2 * np.pi / tp
    s = 5 / 16 * hs ** 2 * wp ** 4 / w ** 5 * np.exp(-1.25 * (wp / w) ** 4)
    a = np.sqrt(2 * s * 2.3 / w.size)
    we = encounter_frequency(w, v, 0.0)
    ph = rng.uniform(0, 2 * np.pi, w.size)
    t = np.arange(int(round(duration / DT))) * DT
    eta = np.cos(np.outer(t, we) + ph) @ a
    trans = tf.pitch(w, v, 0.0) * np.exp(-1j * transport_wavenumber(we, v, 0.0)
                                         * tf.default_probe_x_m())
    pitch = np.real(np.exp(1j * (np.outer(t, we) + ph)) @ (a * trans))
    return t, eta, pitch


def _push_all(engine, t, eta):
    out = []
    for ti, ei in zip(t, eta):
        out.extend(engine.push(ti, ei))
    return out


def _run_with_pitch(engine, t, eta, pitch, pitch_lead=0):
    """Feed waves and pitch; pitch_lead > 0: pitch runs that many samples ahead of the waves
    (< 0: behind).  Returns (trajectories, stds) of every grid step."""
    traj, std = [], []
    j = 0
    for i, (ti, ei) in enumerate(zip(t, eta)):
        for p in engine.push(ti, ei):
            traj.append(p.trajectory_rad)
            std.append(p.trajectory_std_rad)
        engine.runner.release()  # as the node does after publishing
        while j < t.size and j <= i + pitch_lead:
            engine.push_pitch(t[j], pitch[j])
            j += 1
    while j < t.size:
        engine.push_pitch(t[j], pitch[j])
        j += 1
    return np.array(traj), np.array(std)


def feed_as_the_node(engine, trial) -> list:
    """The node's order per sample: the wave, the IMU's pitch, then the heave ImuHeave makes
    of its specific force and orientation (once settled); returns the predictions."""
    feed, preds = ImuHeave(), []
    q, f = trial["imu_orientation"], trial["imu_specific_force"]
    for i, t in enumerate(trial.t_s):
        preds.extend(engine.push(t, trial["eta_probe"][i]))
        engine.push_pitch(t, trial["imu_pitch"][i])
        z = feed.sample(float(t), tuple(q[i]), tuple(f[i]))
        if z is not None:
            engine.push_heave(t, *z)
    return preds


def measured_heave(trial):
    """The trial's heave as ``evaluate`` feeds it: ImuHeave of the IMU record, once settled."""
    return ShipRecord(*(np.zeros(0),) * 4, *settled_heave(
        trial.t_s, trial["imu_orientation"], trial["imu_specific_force"]))


def run_trial(engine, trial, ship):
    """``evaluate``'s stream of ``trial`` through ``engine`` with ``ship`` (a ShipRecord):
    (run_stream's arrays, the predictions, the engine)."""
    preds = []
    out = run_stream(engine, trial.t_s, trial["eta_probe"], trial.t_s, trial["imu_pitch"],
                     on_prediction=preds.append, ship=ship)
    return out, preds, engine
