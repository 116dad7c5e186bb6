#!/usr/bin/env python3
"""Heave-compensation figures: filter response, SS6 accuracy, drift over an hour, noise, speed.

    python benchmarks/heave_compensation.py [--quick] [--docs] [--hours 1] [--rate 10]

Uses the project simulator (SS6: Hs 5 m, Tp 12.4 s, 20 kn head seas, Forrestal) and, for the
accelerometer-noise and bias sensitivity, the independent ``KinematicMount`` signal.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.physics.units import knots_to_m_s  # noqa: E402
from ship_motion_predictor.sensor.heave_compensation import HeaveCompensator, HeaveFilter  # noqa: E402
from ship_motion_predictor.sim.kinematic_mount import KinematicMount  # noqa: E402
from ship_motion_predictor.sim.simulator import SeaTrial, TrialConfig  # noqa: E402

ABOUT = """The bow wave probe's heave compensation: the wave elevation is the mount's height (from
the mount IMU's specific force, high-passed) minus the measured range.  Shown: the
complementary filter's response, its accuracy on a linear-simulation trial of the carrier (SS6,
20 kn head seas) for several corner frequencies, its drift over 10-minute windows, and the
error under accelerometer bias and noise on an independent kinematic mount signal."""


def run(comp, t, d, f_key, bias=0.0, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    f = d[f_key] + [0.0, 0.0, bias]
    if noise:
        f = f + rng.normal(0.0, noise, f.shape)
    out = []
    t0 = time.perf_counter()
    for i in range(t.size):
        out += comp.add_imu(t[i], d["orientation"][i], f[i])
        out += comp.add_range(t[i], d["range"][i])
    dt = time.perf_counter() - t0
    te = np.array([e.t for e in out])
    eta = np.array([e.eta for e in out])
    st = np.array([e.settled for e in out])
    return te, eta, st, dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    common.add_flags(ap, "a 15-minute trial and a 20-minute kinematic run")
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=10.0, help="IMU = range rate, Hz")
    a = ap.parse_args(argv)
    page = common.Report(a, __file__, "Heave compensation", ABOUT, argv)
    dur = 900.0 if a.quick else 3600.0 * a.hours
    kin_s = 1200.0 if a.quick else 1800.0

    page.heading("Filter response")
    page.text("H = z_hat / z, corner 0.01 Hz.")
    f = HeaveFilter(0.01)
    rows = []
    for fr in (0.03, 0.05, 0.07, 0.1, 0.124, 0.15, 0.2, 0.3):
        h = f.response(fr)
        rows.append([f"{fr:.3f}", f"{abs(h):.4f}", f"{np.degrees(np.angle(h)):.3f}",
                     f"{abs(1 - h):.4f}"])
    page.table(["f (Hz)", "abs(H)", "phase (deg)", "abs(1 - H)"], rows)

    cfg = TrialConfig(hs_m=5.0, tp_s=12.4, speed_m_s=knots_to_m_s(20), heading_rad=0.0,
                      duration_s=dur, rate_hz=a.rate)
    sea = SeaTrial(cfg)
    t = np.arange(int(dur * a.rate)) / a.rate
    d = sea.sample(t)
    truth = d["eta_probe_true"]
    rms_wave = np.sqrt(np.mean(truth**2))
    unc = np.sqrt(np.mean((sea.mount_height_m - d["range"] - truth) ** 2))
    page.heading("Accuracy against the corner frequency")
    page.text(f"Simulator SS6 (Hs 5 m, Tp 12.4 s), 20 kn head seas, {dur:.0f} s at {a.rate:g} "
              f"Hz: rms wave {rms_wave:.3f} m, rms mount z {np.std(d['mount_z']):.3f} m, "
              f"uncompensated error {unc:.3f} m ({100 * unc / rms_wave:.0f} %).  The time per "
              f"sample is wall time under the load shown above.")
    rows = []
    for fc in (0.005, 0.01, 0.015, 0.02, 0.03):
        comp = HeaveCompensator(sea.mount_height_m, corner_hz=fc)
        te, eta, st, dt = run(comp, t, d, "mount_specific_force")
        e = (eta - truth[np.rint(te * a.rate).astype(int)])[st]
        r = np.sqrt(np.mean(e**2))
        rows.append([f"{fc:.3f}", f"{comp.warmup_s:.0f}", f"{r * 1000:.1f}",
                     f"{100 * r / rms_wave:.2f}", f"{1e6 * dt / t.size:.1f}"])
    page.table(["corner (Hz)", "warm-up (s)", "rms error (mm)", "% of rms wave",
                "us per sample"], rows)

    comp = HeaveCompensator(sea.mount_height_m, corner_hz=0.01)
    te, eta, st, _ = run(comp, t, d, "mount_specific_force")
    e = eta - truth[np.rint(te * a.rate).astype(int)]
    page.heading("Drift")
    page.text("Corner 0.01 Hz: rms and mean error per 10-minute window after the warm-up.")
    rows = []
    for w0 in np.arange(600.0, dur, 600.0):
        m = (te >= w0) & (te < w0 + 600) & st
        if m.any():
            rows.append([f"{w0:.0f}-{w0 + 600:.0f}", f"{1000 * np.sqrt(np.mean(e[m] ** 2)):.1f}",
                         f"{1000 * np.mean(e[m]):+.2f}"])
    page.table(["window (s)", "rms error (mm)", "mean error (mm)"], rows)

    km = KinematicMount(speed_m_s=knots_to_m_s(20), n=80, seed=7)
    tk = np.arange(0, kin_s, 0.05)
    dk = km.sample(tk)
    page.heading("Accelerometer errors")
    page.text(f"KinematicMount, 20 Hz IMU, {kin_s:.0f} s, scored after 600 s.")
    rows = []
    for fc in (0.01, 0.015, 0.02):
        for bias, dens in ((0.0, 0.0), (0.05, 0.0), (0.0, 1e-4), (0.0, 3e-4), (0.0, 1e-3)):
            comp = HeaveCompensator(km.mount_height_m, corner_hz=fc)
            te, eta, st, _ = run(comp, tk, dk, "specific_force", bias, dens * np.sqrt(10.0))
            m = te > 600
            err = eta[m] - km.sample(te[m])["eta_probe_true"]
            rows.append([f"{fc:.3f}", f"{bias:.3f}", f"{dens:.0e}",
                         f"{1000 * np.sqrt(np.mean(err**2)):.1f}"])
    page.table(["corner (Hz)", "bias (m/s^2)", "noise (m/s^2/sqrt(Hz))", "rms error (mm)"], rows)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
