"""Output files: written through a temporary file and renamed; a symlink, FIFO or device is
refused and left untouched; a failed write (disk full) leaves the old file and no temporary."""

import errno
import os

import pytest

from ship_motion_predictor import files
from ship_motion_predictor.bags import writer as bag_writer
from ship_motion_predictor.bags.trial_bags import write_trial
from ship_motion_predictor.physics.transfer_function import RaoTable, read_rao_csv, write_rao_csv
from ship_motion_predictor.sim.simulator import TrialConfig, simulate


def special_targets(tmp_path, suffix=".out"):
    """name -> path of each kind of non-regular target (a symlink to a file, a FIFO: a reader
    would block, a directory), with the file the link points at, to find unchanged afterwards."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = tmp_path / f"link{suffix}"
    link.symlink_to(victim)
    fifo = tmp_path / f"fifo{suffix}"
    os.mkfifo(fifo)
    folder = tmp_path / f"folder{suffix}"
    folder.mkdir()
    return victim, {"symlink": link, "fifo": fifo, "directory": folder}


def test_non_regular_targets_are_refused_and_left_untouched(tmp_path):
    victim, targets = special_targets(tmp_path)
    for kind, path in targets.items():
        before = os.lstat(path)
        with pytest.raises(files.OutputFileError, match="refusing to write"):
            with files.replacing(path) as tmp:
                tmp.write_text("new")
        after = os.lstat(path)
        assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino), kind
    assert victim.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fifo.out", "folder.out", "link.out", "victim.txt"]          # no temporary file
    with pytest.raises(files.OutputFileError, match="FIFO"):
        files.open_new_regular(targets["fifo"])


def test_replacing_writes_whole_file_or_keeps_the_old_one(tmp_path):
    out = tmp_path / "a.txt"
    out.write_text("old")
    with files.replacing_text(out) as fh:
        fh.write("new")
    assert out.read_text() == "new"
    assert os.stat(out).st_mode & 0o777 == 0o644 & ~_umask()
    with pytest.raises(KeyError), files.replacing(out) as tmp:
        tmp.write_text("half")
        raise KeyError("writer failed")
    assert out.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _disk_full_after(monkeypatch, module, n_bytes):
    """``module.os.write`` fails with ENOSPC once ``n_bytes`` were written."""
    real = os.write
    written = [0]

    def write(fd, data):
        if written[0] + len(data) > n_bytes:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written[0] += len(data)
        return real(fd, data)

    monkeypatch.setattr(module.os, "write", write)


def test_trial_bag_on_a_full_disk_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    trial = simulate(TrialConfig(duration_s=30.0, rate_hz=10.0, seed=3))
    out = tmp_path / "trial.mcap"
    out.write_bytes(b"previous bag")
    _disk_full_after(monkeypatch, bag_writer, 20_000)
    with pytest.raises(OSError, match="No space left") as exc:
        write_trial(out, trial)
    assert len(str(exc.value).splitlines()) == 1
    assert out.read_bytes() == b"previous bag"
    assert [p.name for p in tmp_path.iterdir()] == ["trial.mcap"]


def test_text_file_on_a_full_disk_leaves_no_temporary(tmp_path, monkeypatch):
    """A buffered text writer fails at close (where it flushes): checked too."""
    import numpy as np

    table = RaoTable(np.array([0.5, 1.0]), np.array([0.0]), np.array([0.0]),
                     np.ones((2, 1, 1), complex), np.ones((2, 1, 1), complex) * 0.01,
                     name="t", length_m=100.0)
    out = tmp_path / "rao.csv"

    class FullFile:
        def __init__(self, path, *_a, **_k):
            self.f = open(path, "w")

        def write(self, text):
            return len(text)           # buffered: the error shows at close

        def close(self):
            self.f.close()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.close()

    monkeypatch.setattr(files, "open", FullFile, raising=False)
    with pytest.raises(files.OutputFileError, match=f"cannot write {out}: No space left"):
        write_rao_csv(table, out)
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    write_rao_csv(table, out)
    assert read_rao_csv(out).length_m == 100.0
