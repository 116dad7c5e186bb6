"""Many bags at once: process pool, order kept, failures isolated, progress, summary."""

import io
import os

import pytest

from ship_motion_predictor.app import batch
from ship_motion_predictor.app.batch import Progress, expand_bags, run_many, summary_table


def fake_evaluation(path):
    if "bad" in path:
        raise ValueError(f"{path} is truncated\nsecond line never shown")
    return {"horizons_s": [0.0, 6.0], "relative_rms_error": [0.1, 0.3],
            "coverage_1sigma": [0.7, 0.68], "pid": os.getpid()}


@pytest.mark.parametrize("jobs", [1, 2])
def test_outcomes_in_order_with_failures_isolated(jobs):
    paths = ["a.mcap", "bad.mcap", "c.mcap"]
    stream = io.StringIO()
    out = run_many(fake_evaluation, paths, jobs, Progress(len(paths), stream))
    assert [o.path for o in out] == paths
    assert out[1].result is None and out[1].error == "bad.mcap is truncated"
    assert out[0].result["relative_rms_error"] == [0.1, 0.3]
    if jobs > 1:
        assert out[0].result["pid"] != os.getpid()  # in worker processes
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("[" + "#" * 30 + "] 3/3 bags")
    table = summary_table(out)
    assert "bad.mcap  error: bad.mcap is truncated" in table
    assert "mean" in table and "0.300" in table


def test_globs_expand_and_an_empty_glob_is_an_error(tmp_path):
    for n in ("x1.mcap", "x2.mcap", "y.mcap"):
        (tmp_path / n).write_bytes(b"")
    got = expand_bags([str(tmp_path / "x*.mcap"), str(tmp_path / "x1.mcap")])
    assert got == [str(tmp_path / "x1.mcap"), str(tmp_path / "x2.mcap")]
    with pytest.raises(ValueError, match="no bag matches"):
        expand_bags([str(tmp_path / "z*.mcap")])


def test_cli_evaluates_a_glob_of_bags_in_parallel(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    cli = str(Path(sys.prefix) / "bin" / "ship-motion-predictor")
    for seed in (1, 2):
        subprocess.run([cli, "simulate", "--out", str(tmp_path / f"t{seed}.mcap"),
                        "--duration-s", "150", "--seed", str(seed)], check=True,
                       capture_output=True)
    single = [json.loads(subprocess.run(
        [cli, "evaluate", str(tmp_path / f"t{s}.mcap"), "--json", "--horizons", "0,6"],
        check=True, capture_output=True, text=True).stdout) for s in (1, 2)]
    proc = subprocess.run([cli, "evaluate", str(tmp_path / "t*.mcap"), "--json", "--jobs", "2",
                           "--horizons", "0,6"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    many = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [m["bag"] for m in many] == [str(tmp_path / "t1.mcap"), str(tmp_path / "t2.mcap")]
    for m, s in zip(many, single):  # the same numbers as one bag at a time
        assert m["relative_rms_error"] == s["relative_rms_error"]
    assert "2/2 bags" in proc.stderr
    proc = subprocess.run([cli, "evaluate", str(tmp_path / "t1.mcap"),
                           str(tmp_path / "missing.mcap")], capture_output=True, text=True)
    assert proc.returncode == 2 and "1 of 2 bags failed" in proc.stderr.splitlines()[-1]
    assert "missing.mcap  error:" in proc.stdout


def test_jobs_capped_at_the_cpus(tmp_path, monkeypatch, capsys):
    """--jobs 256 on 40 bags would start 40 processes, each holding a whole bag: capped at
    the CPUs available, and said so."""
    import argparse

    bags = []
    for i in range(40):
        bags.append(tmp_path / f"b{i:02d}.mcap")
        bags[-1].write_bytes(b"")
    asked = {}

    def fake_run_many(worker, paths, jobs, progress=None):
        asked["jobs"] = jobs
        return [batch.BagOutcome(p, {"horizons_s": [0.0], "relative_rms_error": [0.1]}, None,
                                 0.0) for p in paths]

    monkeypatch.setattr(batch, "run_many", fake_run_many)
    args = argparse.Namespace(bag=[str(tmp_path / "*.mcap")], jobs=256, json=True, plot=None)
    assert batch.evaluate_many(args, lambda a, p: {})
    cpus = batch.default_jobs()
    assert asked["jobs"] == cpus <= (os.cpu_count() or 1)
    err = capsys.readouterr().err
    assert f"--jobs 256: capped at {cpus}" in err
    args.jobs = 1
    batch.evaluate_many(args, lambda a, p: {})
    assert asked["jobs"] == 1 and "capped" not in capsys.readouterr().err
