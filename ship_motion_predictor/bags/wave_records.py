"""Measured wave records: the Sofar Spotter displacement CSV as a probe elevation series.

The Spotter ``*_FLT.CSV`` columns are ``millis, GPS_Epoch_Time(s), outx(mm), outy(mm),
outz(mm)[, flag]``; ``outz`` is the vertical displacement (mm, up).  :func:`read_spotter_csv`
returns (t in s since the Unix epoch, eta in m) with

* malformed rows and the all-zero start-up rows dropped (counted),
* the slow drift of the raw displacement removed by a zero-phase 4th-order Butterworth
  high-pass (default corner 1/30 Hz, far below the ~4 s waves), segment by segment,
* gaps (> ``gap_s``) kept as gaps: no samples are invented, so downstream input hygiene sees
  them; spikes are kept as recorded for the same reason.
"""

from __future__ import annotations

import csv
import lzma
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import signal


@dataclass
class WaveRecord:
    t_s: np.ndarray
    eta_m: np.ndarray
    source: str
    counts: dict = field(default_factory=dict)

    @property
    def gaps(self) -> np.ndarray:
        """Start times of the gaps longer than 1 s."""
        dt = np.diff(self.t_s)
        return self.t_s[:-1][dt > 1.0]


def read_spotter_csv(path, highpass_hz: float = 1.0 / 30.0, gap_s: float = 1.0) -> WaveRecord:
    """Read a Spotter ``*_FLT.CSV`` (plain, or xz-compressed when the name ends in ``.xz``)."""
    path = Path(path)
    t, z = [], []
    counts = {"rows": 0, "malformed": 0, "zero_rows": 0}
    try:
        fh = (lzma.open(path, "rt", newline="") if path.suffix == ".xz"
              else open(path, newline=""))
    except OSError as exc:
        raise ValueError(f"cannot read wave record {path}: {exc.strerror}") from None
    with fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if not header or "outz(mm)" not in [h.strip() for h in header]:
            raise ValueError(f"{path} is not a Spotter displacement CSV (no 'outz(mm)' column)")
        cols = [h.strip() for h in header]
        it, iz = cols.index("GPS_Epoch_Time(s)"), cols.index("outz(mm)")
        ix, iy = cols.index("outx(mm)"), cols.index("outy(mm)")
        for row in reader:
            counts["rows"] += 1
            try:
                tt, xx, yy, zz = float(row[it]), float(row[ix]), float(row[iy]), float(row[iz])
            except (IndexError, ValueError):
                counts["malformed"] += 1
                continue
            if not (np.isfinite(tt) and np.isfinite(zz)):
                counts["malformed"] += 1
                continue
            if xx == 0.0 and yy == 0.0 and zz == 0.0:
                counts["zero_rows"] += 1
                continue
            t.append(tt)
            z.append(zz / 1000.0)
    t = np.asarray(t)
    z = np.asarray(z)
    order = np.argsort(t, kind="stable")
    t, z = t[order], z[order]
    keep = np.diff(t, prepend=-np.inf) > 0  # (an empty record stays empty)
    counts["duplicate_stamps"] = int((~keep).sum())
    t, z = t[keep], z[keep]
    if t.size < 10:
        raise ValueError(f"{path} holds fewer than 10 usable samples")
    fs = 1.0 / np.median(np.diff(t))
    sos = signal.butter(4, highpass_hz, btype="highpass", fs=fs, output="sos")
    eta = np.empty_like(z)
    breaks = np.concatenate([[0], np.nonzero(np.diff(t) > gap_s)[0] + 1, [t.size]])
    counts["segments"] = int(breaks.size - 1)
    for a, b in zip(breaks[:-1], breaks[1:]):
        seg = z[a:b] - np.mean(z[a:b])
        # filtfilt needs a few times the filter order; very short segments are just de-meaned
        eta[a:b] = signal.sosfiltfilt(sos, seg) if b - a > 60 else seg
    counts["samples"] = int(t.size)
    return WaveRecord(t, eta, str(path), counts)
