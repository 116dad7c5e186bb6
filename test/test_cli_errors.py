"""Every command-line error is one line on stderr with exit status 2, in the project's words;
an output that is not a regular file is refused and left untouched."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import DATA, REPO
from test_files import special_targets

CLI = str(Path(sys.prefix) / "bin" / "ship-motion-predictor")
BAG = REPO / "bags" / "carrier_ss5_20kn_head.mcap"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    cut = d / "cut.mcap"
    cut.write_bytes(BAG.read_bytes()[: BAG.stat().st_size // 2])  # a bag cut at 50 %
    text = d / "notes.mat"
    text.write_text("this is a text file\n" * 50)
    empty = d / "empty.mcap"
    empty.write_bytes(b"")
    shutil.copy(DATA / "s175_shipx.mat", d / "s175.mat")
    rao_head = "omega_rad_s,speed_m_s,heading_deg,heave_amp_m_per_m,heave_phase_rad," \
               "pitch_amp_rad_per_m,pitch_phase_rad\n"
    rows = "0.3,0,0,1,0,0.001,-1.57\n0.6,0,0,0.9,0,0.004,-1.6\n"
    for name, length in (("nan", "nan"), ("negative", "-175"), ("inf", "inf"), ("text", "long")):
        (d / f"rao_{name}_length.csv").write_text(f"# length_m: {length}\n{rao_head}{rows}")
    (d / "rao_no_rows.csv").write_text(f"# length_m: 175\n{rao_head}")
    (d / "rao_zero_omega.csv").write_text(f"{rao_head}0,0,0,1,0,0,0\n{rows}")
    (d / "rao_one_column.csv").write_text("omega_rad_s\n0.3\n0.6\n")
    (d / "spotter_header.csv").write_text("millis,GPS_Epoch_Time(s),outx(mm),outy(mm),outz(mm)\n")
    (d / "spotter_text.csv").write_text("millis,GPS_Epoch_Time(s),outx(mm),outy(mm),outz(mm)\n"
                                        + "a,b,c,d,e\n" * 20)
    return d


BAD = [
    (["simulate", "--out", "{d}/x.mcap", "--duration-s", "inf"], "--duration-s"),
    (["simulate", "--out", "{d}/x.mcap", "--duration-s", "nan"], "--duration-s"),
    (["simulate", "--out", "{d}/x.mcap", "--sea-state", "9"], "--sea-state"),
    (["simulate", "--out", "{d}/x.mcap", "--speed-kn", "-3"], "-3 kn"),
    (["simulate", "--out", "{d}/x.mcap", "--rate-hz", "0"], "--rate-hz"),
    (["simulate", "--out", "{d}/x.mcap", "--seed", "-1"], "--seed"),
    (["simulate", "--out", "{d}/x.mcap", "--hs-m", "3"], "--hs-m needs --tp-s"),
    (["simulate", "--out", "{d}/x.mcap", "--heading-deg", "150", "--duration-s", "10"],
     "following sea"),
    (["simulate"], "--out"),
    (["evaluate", "{d}/cut.mcap"], "cut.mcap"),
    (["evaluate", "{d}/empty.mcap"], "empty.mcap"),
    (["evaluate", "{d}/missing.mcap"], "missing.mcap"),
    (["evaluate", str(BAG), "--horizons", "1e308"], "--horizons"),
    (["evaluate", str(BAG), "--horizons", "a,b"], "--horizons"),
    (["evaluate", str(BAG), "--method", "oracle"], "--method"),
    (["evaluate-waves", "{d}/cut.mcap"], "cut.mcap"),
    (["bag", "info", "{d}/notes.mat"], "notes.mat"),
    (["kernel", "--horizon-s", "-5"], "--horizon-s"),
    (["kernel", "--rao", "{d}/notes.mat"], "notes.mat"),
    (["rao", "convert-mss", "{d}/notes.mat", "--out", "{d}/o.csv"], "notes.mat"),
    (["rao", "convert-mss", "{d}/missing.mat", "--out", "{d}/o.csv"], "no such file"),
    (["import-waves", "{d}/notes.mat", "--out", "{d}/w.mcap"], "Spotter"),
    (["frobnicate"], "invalid choice"),
]

#: run in this process through ``cli.main`` (no interpreter start-up: fast); an exception
#: that escapes main() fails the test like a traceback would
BAD_IN_PROCESS = [
    # header keys checked like the columns; numpy's words never reach the user
    (["kernel", "--rao", "{d}/rao_nan_length.csv"], "length_m"),
    (["kernel", "--rao", "{d}/rao_negative_length.csv"], "length_m"),
    (["kernel", "--rao", "{d}/rao_inf_length.csv"], "length_m"),
    (["kernel", "--rao", "{d}/rao_text_length.csv"], "length_m"),
    (["kernel", "--rao", "{d}/rao_no_rows.csv"], "no rows"),
    (["kernel", "--rao", "{d}/rao_zero_omega.csv"], "omega_rad_s must be > 0"),
    (["kernel", "--rao", "{d}/rao_one_column.csv"], "lacks column"),
    (["evaluate", str(BAG), "--rao", "{d}/rao_negative_length.csv"], "rao_negative_length.csv"),
    (["import-waves", "{d}/spotter_header.csv", "--out", "{d}/w.mcap"], "usable samples"),
    (["import-waves", "{d}/spotter_text.csv", "--out", "{d}/w.mcap"], "usable samples"),
    # a trial too large to hold in memory is refused before anything is allocated
    (["simulate", "--out", "{d}/x.mcap", "--duration-s", "604800", "--rate-hz", "1000"],
     "limit of 6,048,000"),
    (["simulate", "--out", "{d}/x.mcap", "--duration-s", "86400", "--rate-hz", "100"],
     "samples"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a[:3]) for a, _ in BAD])
def test_bad_input_is_one_line_exit_2(files, args, message):
    argv = [a.format(d=files) for a in args]
    proc = subprocess.run([CLI, *argv], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]
    assert not list(files.glob("*.part")) and not list(files.glob(".*.part"))


@pytest.mark.parametrize("args, message", BAD_IN_PROCESS,
                         ids=[" ".join(a[:3]) for a, _ in BAD_IN_PROCESS])
def test_bad_input_in_process_is_one_line_exit_2(files, capsys, args, message):
    from ship_motion_predictor.app.cli import main

    assert main([a.format(d=files) for a in args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not list(files.glob("*.part")) and not list(files.glob(".*.part"))


def _untouched_targets(d):
    """Non-regular files as ``--out`` (test_files.special_targets, and /dev/full as root);
    (the symlink's file, the targets)."""
    victim, named = special_targets(d, ".mcap")
    targets = list(named.values())
    if os.geteuid() == 0 and os.path.exists("/dev/full"):
        targets.append(Path("/dev/full"))  # as root a rename would replace the device node
    return victim, targets


def _identity(path):
    st = os.lstat(path)
    return st.st_mode, st.st_ino, st.st_rdev


@pytest.mark.parametrize("command", [
    ["simulate", "--duration-s", "5", "--out"],
    ["rao", "convert-mss", str(DATA / "s175_shipx.mat"), "--out"],
    ["kernel", "--csv"],
    ["kernel", "--plot"],
    ["import-waves", str(DATA / "spotter1945_clallam_bay_2021_FLT.csv.xz"), "--out"],
    ["bag", "recover", str(BAG), "--out"],
], ids=lambda c: " ".join(c[:2]))
def test_non_regular_output_is_refused_and_left_untouched(tmp_path, capsys, command):
    from ship_motion_predictor.app.cli import main

    victim, targets = _untouched_targets(tmp_path)
    for target in targets:
        before = _identity(target)
        assert main([*command, str(target)]) == 2, target
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "refusing to write" in lines[0], lines
        assert _identity(target) == before, target
    assert victim.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fifo.mcap", "folder.mcap", "link.mcap", "victim.txt"]


@pytest.mark.skipif(os.geteuid() != 0, reason="/dev/full can only be replaced by root")
def test_dev_full_as_output_stays_a_device():
    before = _identity("/dev/full")
    proc = subprocess.run([CLI, "simulate", "--duration-s", "5", "--out", "/dev/full"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "wrote" not in proc.stdout, proc.stdout
    assert "character device" in proc.stderr
    assert _identity("/dev/full") == before
