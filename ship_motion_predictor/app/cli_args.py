"""The argument parser of ``ship-motion-predictor`` (flags, ranges, units as typed).

Knots and degrees appear only here, in flag names that say so; a bad value is one line on
stderr and exit status 2 (argparse's, without the usage block).
"""

from __future__ import annotations

import argparse
import math

from ..deck.landing_window import TRUSTED, WINDOW_RULES
from ..engine.config import DEFAULT_METHOD, METHODS
from ..sim.wave_radar import RadarConfig

DESCRIPTION = "ship-motion-predictor: the offline commands"
DEFAULT_HORIZONS = "0,2,4,6,8"


MAX_HORIZON_S = 60.0  #: beyond any useful wave-probe horizon (the kernel spans ~36 s)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``prog: error: message``, exit 2), never a usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def number(lo: float, hi: float, unit: str = "", integer: bool = False, lo_open: bool = False):
    """argparse type: a finite number in [lo, hi] (``lo_open``: (lo, hi]); ``unit`` as typed."""
    def parse(text: str):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a{'n integer' if integer else ' number'}: "
                                             f"{text!r}") from None
        if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
            left = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(f"{text} {unit} is outside {left}{lo:.10g}, {hi:.10g}]"
                                             .replace("  ", " "))
        return v
    return parse


def _floats(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}") from None
    if not values or any(not math.isfinite(v) or not 0 <= v <= MAX_HORIZON_S for v in values):
        raise argparse.ArgumentTypeError(
            f"horizons must be in [0, {MAX_HORIZON_S:g}] s: {text!r}")
    return values


def _probability(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"a probability in [0, 1) is needed: {text!r}")
    return v


def _add_ship(p):
    g = p.add_mutually_exclusive_group()
    g.add_argument("--ship", choices=["forrestal", "box"],
                   help="built-in ship (default forrestal), or box: the closed form for the "
                        "hull particulars below")
    g.add_argument("--rao", metavar="FILE.csv", help="RAO table CSV (docs/file_formats.md)")
    for flag, kind, text in (("--length-m", "m", "L_pp"), ("--beam-m", "m", "beam B"),
                             ("--draft-m", "m", "draught T")):
        p.add_argument(flag, type=number(0, 2000, kind, lo_open=True),
                       help=f"with --ship box: {text}, m")
    p.add_argument("--block-coefficient", type=number(0, 1, lo_open=True),
                   help="with --ship box: block coefficient C_B")


def _add_conditions(p, defaults: bool):
    d = (lambda v: v) if defaults else (lambda v: None)
    p.add_argument("--speed-kn", type=number(0, 60, "kn"), default=d(20.0),
                   help="forward speed, knots")
    p.add_argument("--heading-deg", type=number(-360, 360, "deg"), default=d(0.0),
                   help="wave heading beta, deg: 0 head seas, 90 beam seas")
    p.add_argument("--probe-x-m", type=number(-1000, 1000, "m"), default=None,
                   help="probe x relative to the CG, m (default L/2 + 15.24 m, or the trial's)")


def _add_radar(p) -> None:
    """The ``--radar`` flags of ``simulate`` (defaults: :class:`RadarConfig`'s)."""
    d = RadarConfig()
    p.add_argument("--radar", action="store_true",
                   help="add a wave radar: /wave_radar/elevation (PointCloud2), one scan per "
                        "antenna rotation (docs/how_it_works.md)")
    for flag, kind, lo, hi, default, text in (
            ("--radar-range-min-m", "m", 0, 20000, d.range_min_m, "nearest range"),
            ("--radar-range-max-m", "m", 0, 20000, d.range_max_m, "farthest range"),
            ("--radar-range-cell-m", "m", 0, 5000, d.range_cell_m, "range cell size"),
            ("--radar-sector-deg", "deg", 0, 360, math.degrees(d.sector_rad),
             "sector width about the bow (360: all round)"),
            ("--radar-azimuth-cell-deg", "deg", 0, 360, math.degrees(d.azimuth_cell_rad),
             "azimuth cell size"),
            ("--radar-rotation-period-s", "s", 0, 60, d.rotation_period_s,
             "antenna rotation period"),
            ("--radar-antenna-height-m", "m", 0, 500, d.antenna_height_m,
             "antenna height above the calm water (shadowing)"),
            ("--radar-noise-factor", "", 0, 10, d.noise_factor,
             "elevation noise std as a share of the sea's rms elevation"),
            ("--radar-gain", "", 0, 10, d.gain, "inversion gain error (elevation scale)")):
        lo_open = flag not in ("--radar-range-min-m", "--radar-noise-factor")
        p.add_argument(flag, type=number(lo, hi, kind, lo_open=lo_open), default=None,
                       help=f"with --radar: {text}{', ' + kind if kind else ''} "
                            f"(default {default:g})")


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="ship-motion-predictor", description=DESCRIPTION)
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="write a simulated sea trial (MCAP)")
    p.add_argument("--out", required=True, metavar="FILE.mcap")
    _add_ship(p)
    ss = p.add_mutually_exclusive_group()
    ss.add_argument("--sea-state", type=int, choices=[5, 6], default=None)
    ss.add_argument("--hs-m", type=number(0, 30, "m", lo_open=True), default=None,
                    help="significant wave height, m")
    p.add_argument("--tp-s", type=number(0, 60, "s", lo_open=True), default=None,
                   help="peak period, s (with --hs-m)")
    p.add_argument("--spectrum", choices=["bretschneider", "jonswap"], default="bretschneider")
    _add_conditions(p, defaults=False)  # 20 kn head seas, or the manoeuvre's start
    p.add_argument("--manoeuvre", metavar="FILE.csv",
                   help="speed and heading orders (time_s,speed_kn,heading_deg: each row the "
                        "order from that time on, reached at 1 deg/s and 1 kn per 20 s; a row "
                        "at 0 s is the start; docs/file_formats.md)")
    p.add_argument("--spreading", type=number(0, 100), default=0.0,
                   help="cos^2s spreading exponent s (0 = long-crested)")
    p.add_argument("--noise-m", type=number(0, 10, "m"), default=0.0,
                   help="probe/range noise std, m")
    p.add_argument("--duration-s", type=number(0, 7 * 86400.0, "s", lo_open=True),
                   default=1200.0)
    p.add_argument("--rate-hz", type=number(0, 1000, "Hz", lo_open=True), default=10.0)
    p.add_argument("--seed", type=number(0, 2**32 - 1, integer=True), default=1)
    p.add_argument("--imu-noise-deg", type=number(0, 10, "deg"), default=0.02,
                   help="ship IMU pitch noise, deg rms (default %(default)s)")
    p.add_argument("--imu-bias-deg", type=number(0, 10, "deg"), default=0.02,
                   help="amplitude of the ship IMU's slow pitch bias, deg (default %(default)s)")
    p.add_argument("--imu-accel-noise-density", type=number(0, 1, "m/s^2/sqrt(Hz)"),
                   default=0.0,
                   help="ship IMU accelerometer white-noise density, m/s^2/sqrt(Hz) (default 0: "
                        "ideal; a Kongsberg MRU 5: 6e-4)")
    p.add_argument("--imu-accel-bias", type=number(0, 10, "m/s^2"), default=0.0,
                   help="ship IMU accelerometer bias on every axis, m/s^2 (default 0; an MRU 5: "
                        "0.01)")
    _add_radar(p)

    for name, helptext in (("evaluate", "score pitch predictions on a bag"),
                           ("evaluate-waves", "score the wave forecast on a bag")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("bag", metavar="FILE.mcap", nargs="+",
                       help="one or more bags or glob patterns (several: run in parallel)")
        p.add_argument("--jobs", type=number(1, 256, integer=True), default=None,
                       help="processes for several bags (default: the core count)")
        if name == "evaluate":
            _add_ship(p)
            _add_conditions(p, defaults=False)
            p.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                           help="kernel, hybrid, adaptive or radar (with the bag's "
                                "/wave_radar/elevation; default %(default)s)")
            p.add_argument("--horizons", type=_floats, default=_floats(DEFAULT_HORIZONS),
                           help="comma-separated horizons, s")
            p.add_argument("--plot", metavar="FILE.png")
            p.add_argument("--no-follow", action="store_true",
                           help="keep the kernel at the trial's speed and heading (by default "
                                "it follows /ship/velocity and the yaw of /ship/imu, as the "
                                "node does)")
            p.add_argument("--waves-from-deg", type=number(-180, 180, "deg"), default=None,
                           help="direction the waves come from, ENU deg (default: the "
                                "trial's heading at the first measured yaw)")
            p.add_argument("--no-online-pitch", action="store_true",
                           help="do not feed the measured pitch back into the engine (its std "
                                "then comes from the wave statistics alone)")
            p.add_argument("--windows", action="store_true",
                           help="also score the landing-window go calls against the actual "
                                "deck motion, beside the baseline (go when within limits now)")
            p.add_argument("--window-rule", choices=WINDOW_RULES, default=TRUSTED,
                           help="next window announced: trusted = its minimum length within "
                                "the trust horizon; trusted_start = its start (default "
                                "%(default)s)")
            p.add_argument("--window-probability", type=_probability, default=0.0,
                           help="0: windows by the 2-sigma margin (default); in (0, 1): "
                                "announced when the probability of the whole window is at "
                                "least this")
        else:
            p.add_argument("--horizons", type=_floats, default=_floats("1,2,3,4,5"))
        p.add_argument("--score-from-s", type=number(0, 1e9, "s"), default=0.0,
                       help="score only predictions for instants at least this long after "
                            "the record's first sample (leave out warm-up and learning)")
        p.add_argument("--json", action="store_true",
                       help="print one JSON object (per bag, one per line)")

    p = sub.add_parser("kernel", help="the Kaplan kernel K(t)")
    _add_ship(p)
    _add_conditions(p, defaults=True)
    p.add_argument("--horizon-s", type=number(0, MAX_HORIZON_S, "s"), default=6.0)
    p.add_argument("--rate-hz", type=number(0, 1000, "Hz", lo_open=True), default=10.0)
    p.add_argument("--csv", metavar="FILE")
    p.add_argument("--plot", metavar="FILE.png")

    p = sub.add_parser("import-waves", help="Spotter displacement CSV -> bag with /wave_height")
    p.add_argument("csv", metavar="CSV")
    p.add_argument("--out", required=True, metavar="FILE.mcap")
    p.add_argument("--highpass-hz", type=number(0, 1, "Hz", lo_open=True), default=1.0 / 30.0)

    p = sub.add_parser("rao", help="RAO tables")
    rsub = p.add_subparsers(dest="rao_command", required=True)
    q = rsub.add_parser("convert-mss", help="MSS/ShipX vessel .mat -> RAO CSV")
    q.add_argument("mat", metavar="FILE.mat")
    q.add_argument("--out", required=True, metavar="FILE.csv")
    q = rsub.add_parser("fit", help="heave and pitch RAOs fitted from recorded trials (probe "
                                    "and IMU) -> RAO CSV")
    q.add_argument("bag", metavar="TRIAL.mcap", nargs="+",
                   help="one trial per speed x heading (several: one table, a full grid)")
    q.add_argument("--out", required=True, metavar="FILE.csv")
    q.add_argument("--min-coherence", type=number(0, 1, lo_open=True), default=0.8,
                   help="bins with a lower coherence gamma^2 are not fitted (default "
                        "%(default)s)")
    q.add_argument("--max-bound", type=number(0, 100, lo_open=True), default=None,
                   help="also leave unfitted the bins whose 95 %% amplitude bound is more than "
                        "this fraction of the amplitude (default: no such limit)")
    q.add_argument("--gap-fill", choices=["h1", "interpolate"], default="h1",
                   help="not-fitted bins inside the fitted band: keep their own H1 estimate "
                        "(low_confidence, default) or interpolate between fitted bins")
    q.add_argument("--segment-s", type=number(16, 4096, "s"), default=256.0,
                   help="Welch segment length, s (default %(default)s: 0.025 rad/s bins)")
    q.add_argument("--max-gap-s", type=number(0, 60, "s", lo_open=True), default=0.5,
                   help="longest gap in a record bridged linearly; longer: refused "
                        "(default %(default)s)")
    q.add_argument("--heave-source", choices=["imu", "truth"], default="imu",
                   help="imu: heave measured from /ship/imu's specific force (default); "
                        "truth: a simulated trial's /sim/heave (not a measurement)")
    _add_conditions(q, defaults=False)
    q.add_argument("--length-m", type=number(0, 2000, "m", lo_open=True), default=None,
                   help="L_pp written in the table (the predictor's default probe position)")
    q.add_argument("--name", default=None, help="the table's name (default: fitted from "
                                                "trials)")

    p = sub.add_parser("bag", help="bag tools")
    bsub = p.add_subparsers(dest="bag_command", required=True)
    q = bsub.add_parser("info", help="summary of an MCAP file")
    q.add_argument("bag", metavar="FILE.mcap")
    q = bsub.add_parser("recover", help="rebuild a bag cut short (SIGKILL, power loss)")
    q.add_argument("bag", metavar="BROKEN.mcap")
    q.add_argument("--out", required=True, metavar="FIXED.mcap")

    p = sub.add_parser("demo", help="the main job on the built-in default trial")
    p.add_argument("--out-dir", default="out", help="where the bag and plot go (default out/)")
    p.add_argument("--offline", action="store_true",
                   help="simulate + evaluate without starting ROS 2 nodes")
    return ap
