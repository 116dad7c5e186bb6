"""``ship-motion-predictor``: the offline commands.

    simulate        write a simulated sea trial as a ROS 2 MCAP bag
    evaluate        score pitch (and heave) predictions (kernel | hybrid | adaptive) on a bag
                    against /ship/imu (and /sim/heave); --windows: the landing-window calls too
    evaluate-waves  score the wave forecast alone on a bag's /wave_height
    kernel          print/plot the Kaplan kernel K(t) and its truncation (Eqs. 34-39)
    import-waves    turn a Spotter buoy CSV into a bag with /wave_height
    rao convert-mss convert an MSS/ShipX vessel .mat into the RAO CSV format
    rao fit         fit heave and pitch RAOs from recorded trials (probe + IMU) into one
                    RAO CSV, with coherence, bounds and the rows not fitted flagged
    bag info | recover
    demo            the main job (see docs/getting_started.md)

Knots and degrees appear only here, in flag names that say so; everything inside is SI.
Bad arguments and bad files give one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import os

# One BLAS thread, as the node runs (nodes/predictor.py) and the tests: the engine's products
# are small, so OpenBLAS's worker threads only add wake-ups (on a busy machine that made
# ``evaluate`` several times slower) and ``--jobs`` processes would oversubscribe the cores;
# the offline numbers are then the node's, to the last bit.  Must precede numpy.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import math
import sys

from ..deck.landing_window import WindowSettings
from ..physics.units import knots_to_m_s
from . import json_out
from .batch import evaluate_many
from .cli_args import parser


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


_HULL_FLAGS = {"length_m": "--length-m", "beam_m": "--beam-m", "draft_m": "--draft-m",
               "block_coefficient": "--block-coefficient"}


def _hull(args) -> dict:
    """The hull particulars given as flags (all four with --ship box, none without)."""
    hull = {k: getattr(args, k, None) for k in _HULL_FLAGS}
    given = [_HULL_FLAGS[k] for k, v in hull.items() if v is not None]
    if getattr(args, "ship", None) == "box":
        missing = [_HULL_FLAGS[k] for k, v in hull.items() if v is None]
        if missing:
            raise CliError(f"--ship box needs {', '.join(missing)}")
    elif given:
        raise CliError(f"{', '.join(given)}: only with --ship box")
    return {k: v for k, v in hull.items() if v is not None}


# --------------------------------------------------------------------------- commands

def _transfer_function(args, meta=None):
    from ..physics.transfer_function import PARTICULARS, load_transfer_function

    rao = getattr(args, "rao", None)
    ship = getattr(args, "ship", None)
    hull = _hull(args)
    if not rao and not ship and meta:
        rao = meta.get("rao_path") or None
        ship = meta.get("ship") or None
        if ship == "box":  # a box trial's bag keeps its particulars
            hull = {k: float(meta[k]) for k in PARTICULARS if meta.get(k) not in (None, "")}
    return load_transfer_function(ship, rao, hull)


def _check_start(args, cfg) -> None:
    """A --speed-kn or --heading-deg given beside a --manoeuvre order at 0 s (where the ship
    starts) must agree with it."""
    for flag, given, value, wanted in (
            ("--speed-kn", args.speed_kn, knots_to_m_s, cfg.speed_m_s),
            ("--heading-deg", args.heading_deg, math.radians, cfg.heading_rad)):
        if given is not None and not math.isclose(value(given), wanted, abs_tol=1e-9):
            raise CliError(f"{flag} {given:g} disagrees with the order at 0 s in "
                           f"{args.manoeuvre} (the ship starts in it): give one or the other")


def cmd_simulate(args):
    from ..bags.trial_bags import write_trial
    from ..physics.units import m_s_to_knots
    from ..physics.wave_spectrum import SEA_STATES
    from ..sim.manoeuvre import with_manoeuvre
    from ..sim.ship_path import read_schedule
    from ..sim.simulator import TrialConfig, simulate
    from .radar_trial import radar_config, radar_extra

    if args.hs_m is not None:
        if args.tp_s is None:
            raise CliError("--hs-m needs --tp-s")
        hs, tp = args.hs_m, args.tp_s
    else:
        if args.tp_s is not None:
            raise CliError("--tp-s goes with --hs-m (or use --sea-state)")
        hs, tp = SEA_STATES[args.sea_state or 6]
    orders = read_schedule(args.manoeuvre) if args.manoeuvre else ()
    speed_kn = args.speed_kn if args.speed_kn is not None else 20.0
    heading_deg = args.heading_deg if args.heading_deg is not None else 0.0
    cfg = TrialConfig(ship=args.ship or "forrestal", rao_path=args.rao, **_hull(args),
                      speed_m_s=knots_to_m_s(speed_kn),
                      heading_rad=math.radians(heading_deg), hs_m=hs, tp_s=tp,
                      spectrum=args.spectrum, spreading_s=args.spreading,
                      imu_pitch_noise_deg=args.imu_noise_deg,
                      imu_pitch_bias_deg=args.imu_bias_deg,
                      imu_accel_noise_density=args.imu_accel_noise_density,
                      imu_accel_bias_m_s2=args.imu_accel_bias,
                      probe_x_m=args.probe_x_m, noise_m=args.noise_m,
                      duration_s=args.duration_s, rate_hz=args.rate_hz, seed=args.seed)
    if orders:
        cfg = with_manoeuvre(cfg, orders)
        _check_start(args, cfg)
        speed_kn, heading_deg = m_s_to_knots(cfg.speed_m_s), math.degrees(cfg.heading_rad)
    cfg.validate()
    radar = radar_config(args)
    trial = simulate(cfg)
    path = write_trial(args.out, trial, [radar_extra(trial, radar)] if radar else ())
    turns = f", {len(orders)} manoeuvre orders ({args.manoeuvre})" if orders else ""
    print(f"wrote {path}: {cfg.duration_s:g} s at {cfg.rate_hz:g} Hz, Hs {hs:g} m, "
          f"Tp {tp:g} s, {speed_kn:g} kn, heading {heading_deg:g} deg{turns}"
          + (", with the wave radar" if radar else ""))


def trial_conditions(args, meta: dict):
    """The engine setup of ``evaluate``: ship, speed (m/s), heading (rad), probe x (m) and
    method; flags over bag metadata."""
    from ..engine.config import StreamingConfig
    from ..engine.setup import EngineSetup
    from ..engine.ship_conditions import FollowConfig

    def pick(flag_value, key, convert, what):
        if flag_value is not None:
            return convert(flag_value)
        if key in meta and meta[key] not in ("", "None"):
            return float(meta[key])
        raise CliError(f"the bag has no trial metadata for {what}: give {key_flags[key]}")

    key_flags = {"speed_m_s": "--speed-kn", "heading_rad": "--heading-deg",
                 "probe_x_m": "--probe-x-m"}
    tf = _transfer_function(args, meta)
    speed = pick(args.speed_kn, "speed_m_s", knots_to_m_s, "the speed")
    heading = pick(args.heading_deg, "heading_rad", math.radians, "the heading")
    if args.probe_x_m is not None:
        probe = args.probe_x_m
    elif meta.get("probe_x_m") not in (None, "", "None"):
        probe = float(meta["probe_x_m"])
    else:
        probe = None  # the transfer function's default
    follow = FollowConfig(
        speed=not args.no_follow, heading=not args.no_follow,
        waves_from_rad=math.radians(args.waves_from_deg) if args.waves_from_deg is not None
        else None)
    return EngineSetup(transfer_function=tf, speed_m_s=speed, heading_rad=heading,
                       probe_x_m=probe,
                       config=StreamingConfig(method=args.method, follow=follow)).resolved()


def evaluate_result(args, path: str) -> dict:
    """``evaluate`` of one bag: the result dict (``series`` with --plot)."""
    from ..bags import trial_bags as bag_io
    from .evaluation import evaluate_bag

    setup = trial_conditions(args, bag_io.read_metadata(path))
    windows = ({args.window_rule: WindowSettings(window_rule=args.window_rule,
                                                 probability_required=args.window_probability)}
               if args.windows else None)
    return evaluate_bag(path, setup, horizons_s=args.horizons,
                        online_pitch=not args.no_online_pitch, windows=windows,
                        score_from_s=args.score_from_s, series=bool(args.plot))


def evaluate_waves_result(args, path: str) -> dict:
    """``evaluate-waves`` of one bag."""
    from ..bags import trial_bags as bag_io
    from .wave_evaluation import evaluate_wave_forecast

    t, eta = bag_io.read_wave_height(path)
    return evaluate_wave_forecast(t, eta, args.horizons, score_from_s=args.score_from_s)


def cmd_evaluate(args):
    from .evaluation import format_table

    if evaluate_many(args, evaluate_result):
        return
    result = evaluate_result(args, args.bag)
    if args.plot:
        from .plotting import plot_evaluation

        plot_evaluation(result, args.plot)
        result["plot"] = args.plot
    if args.json:
        print(json_out.dumps({k: v for k, v in result.items() if k != "series"}))
    else:
        print(format_table(result))
        if args.plot:
            print(f"plot: {args.plot}")


def cmd_evaluate_waves(args):
    from .evaluation import format_table

    if evaluate_many(args, evaluate_waves_result):
        return
    result = evaluate_waves_result(args, args.bag)
    print(json_out.dumps(result) if args.json else format_table(result))


def cmd_kernel(args):
    import numpy as np

    from ..engine.setup import EngineSetup
    from ..physics.kernel import DEFAULT_EFFECTIVE_LENGTH_S

    setup = EngineSetup(transfer_function=_transfer_function(args),
                        speed_m_s=knots_to_m_s(args.speed_kn),
                        heading_rad=math.radians(args.heading_deg),
                        probe_x_m=args.probe_x_m).resolved()
    tf, probe = setup.transfer_function, setup.probe_x_m
    k = setup.kernel()
    dt = 1.0 / args.rate_hz
    t = np.arange(-20.0, args.horizon_s + DEFAULT_EFFECTIVE_LENGTH_S + dt / 2, dt)
    values = k(t)
    frac = k.energy_fractions(args.horizon_s)
    print(f"kernel: {tf.name}, {args.speed_kn:g} kn, heading {args.heading_deg:g} deg, "
          f"probe x1 = {probe:.2f} m, horizon T = {args.horizon_s:g} s, "
          f"tau_e = {DEFAULT_EFFECTIVE_LENGTH_S:g} s")
    print(f"energy at t < 0 (dropped by Eq. 35): {100 * frac.noncausal:.2f} %")
    print(f"energy in [0, T) (dropped by Eq. 38): {100 * frac.within_horizon:.2f} %")
    print(f"energy beyond T + tau_e: {100 * frac.beyond_effective_length:.2f} %")
    peak = int(np.argmax(np.abs(values)))
    print(f"peak |K| = {abs(values[peak]):.4g} rad/m/s at t = {t[peak]:.1f} s")
    if args.csv:
        from ..files import replacing

        with replacing(args.csv) as tmp:
            np.savetxt(tmp, np.column_stack([t, values, (t >= args.horizon_s) * values]),
                       delimiter=",", header="t_s,kernel_rad_per_m_s,truncated_rad_per_m_s",
                       comments="", fmt="%.9g")
        print(f"csv: {args.csv}")
    if args.plot:
        from .plotting import plot_kernel

        plot_kernel(t, values, args.horizon_s, args.plot,
                    title=f"{tf.name}, {args.speed_kn:g} kn, beta {args.heading_deg:g} deg")
        print(f"plot: {args.plot}")


def cmd_import_waves(args):
    from ..bags.trial_bags import write_wave_record
    from ..bags.wave_records import read_spotter_csv

    rec = read_spotter_csv(args.csv, highpass_hz=args.highpass_hz)
    path = write_wave_record(args.out, rec)
    c = rec.counts
    print(f"wrote {path}: {c['samples']} samples over {(rec.t_s[-1] - rec.t_s[0]) / 3600:.2f} h, "
          f"{len(rec.gaps)} gaps > 1 s kept, {c['zero_rows']} zero rows and "
          f"{c['malformed']} malformed rows dropped")


def cmd_rao(args):
    if args.rao_command == "fit":
        from ..physics.fitted_rao import FitRule
        from .rao_fit import FitOptions, fit_trials, summary

        opts = FitOptions(
            rule=FitRule(min_coherence=args.min_coherence, gap_fill=args.gap_fill,
                         max_bound=args.max_bound if args.max_bound is not None
                         else math.inf),
            segment_s=args.segment_s,
            max_gap_s=args.max_gap_s, heave_source=args.heave_source,
            speed_m_s=knots_to_m_s(args.speed_kn) if args.speed_kn is not None else None,
            heading_rad=math.radians(args.heading_deg) if args.heading_deg is not None
            else None, probe_x_m=args.probe_x_m, length_m=args.length_m)
        result, fits = fit_trials(args.bag, args.out, opts, name=args.name)
        print(summary(result, fits, args.out))
        return
    from ..physics.mss_rao import convert_mss_file

    table = convert_mss_file(args.mat, args.out)
    print(f"wrote {args.out}: {table.omega.size} frequencies x {table.speed_m_s.size} speeds x "
          f"{table.heading_deg.size} headings ({table.name}, L = {table.length_m} m)")


def cmd_bag(args):
    from ..bags import rosbag2 as rosbag2_mcap

    if args.bag_command == "info":
        print(json_out.dumps(rosbag2_mcap.info(args.bag), indent=2, default=str))
    else:
        stats = rosbag2_mcap.recover(args.bag, args.out)
        print(json_out.dumps(stats, default=str))


def cmd_demo(args):
    from .demo import run_demo

    run_demo(args.out_dir, offline=args.offline)


COMMANDS = {"simulate": cmd_simulate, "evaluate": cmd_evaluate,
            "evaluate-waves": cmd_evaluate_waves, "kernel": cmd_kernel,
            "import-waves": cmd_import_waves, "rao": cmd_rao, "bag": cmd_bag, "demo": cmd_demo}


#: the output flags of each command: checked before any work (a symlink, FIFO or device is
#: refused at once, not after a long simulation)
OUTPUTS = ("out", "csv", "plot")


def check_outputs(args) -> None:
    from ..files import check_target

    for name in OUTPUTS:
        value = getattr(args, name, None)
        if isinstance(value, str) and value:
            check_target(value)


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        check_outputs(args)
        COMMANDS[args.command](args)
    except (CliError, ValueError, LookupError, OSError, RuntimeError, ArithmeticError) as exc:
        print(f"ship-motion-predictor {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
