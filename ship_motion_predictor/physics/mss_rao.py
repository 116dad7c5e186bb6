"""MSS toolbox vessel ``.mat`` (ShipX/VERES motion RAOs) -> :class:`RaoTable` / RAO CSV.

Reads ``vessel.motionRAO`` (amplitudes per metre of wave amplitude, rotations in rad/m; phases
in the e^{+i w_e t} convention relative to the wave at the CG, as ours) and maps MSS axes to
REP-103: H_heave = -amp_3 e^{i phase_3}, H_pitch = -amp_5 e^{i phase_5}, beta = 180 deg - MSS
heading (180..90 deg used).  Only ``veres2vessel`` files (RAOs at the CG).  The sources and
physical checks behind this mapping: docs/file_formats.md, "MSS/ShipX vessel files".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .transfer_function import RaoTable, write_rao_csv

#: MSS heading of head seas (deg); MSS 0 deg is following seas.
MSS_HEAD_SEAS_DEG = 180.0
#: MSS DOF indices (0-based) of heave and pitch in ``motionRAO.amp`` / ``.phase``.
MSS_HEAVE, MSS_PITCH = 2, 4


def _field(obj, name: str, where: str):
    try:
        return getattr(obj, name)
    except AttributeError:
        raise ValueError(f"MSS vessel file: {where} has no field '{name}'") from None


def load_mss_vessel(path):
    """Load the ``vessel`` struct of an MSS ``.mat`` file (scipy ``mat_struct``)."""
    import scipy.io
    from scipy.io.matlab import MatReadError

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"cannot read MSS vessel file {path}: no such file")
    try:
        data = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    except FileNotFoundError:
        raise ValueError(f"cannot read MSS vessel file {path}: no such file") from None
    except (MatReadError, OSError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot read MSS vessel file {path}: {exc}") from None
    if "vessel" not in data:
        raise ValueError(f"{path} is not an MSS vessel file (no 'vessel' variable)")
    return data["vessel"]


def mss_complex_rao(vessel, dof: int) -> np.ndarray:
    """Complex MSS RAO ``amp e^{i phase}`` of DOF ``dof`` (0-based), MSS axes and headings.

    Shape (frequencies, headings, speeds), trimmed to the filled speed slots.
    """
    rao = _field(vessel, "motionRAO", "vessel")
    amp = np.asarray(_field(rao, "amp", "vessel.motionRAO")[dof], float)
    phase = np.asarray(_field(rao, "phase", "vessel.motionRAO")[dof], float)
    n_v = np.atleast_1d(_field(vessel, "velocities", "vessel")).size
    if amp.ndim == 2:  # a single speed: squeeze_me dropped the last axis
        amp, phase = amp[:, :, None], phase[:, :, None]
    if amp.shape != phase.shape or amp.ndim != 3 or amp.shape[2] < n_v:
        raise ValueError(
            f"MSS vessel file: motionRAO amp/phase of DOF {dof + 1} have shapes {amp.shape} / "
            f"{phase.shape}, expected (frequencies, headings, >= {n_v} speeds)"
        )
    return amp[:, :, :n_v] * np.exp(1j * phase[:, :, :n_v])


def convert_mss_vessel(vessel, name: str = "mss vessel") -> RaoTable:
    """Heave and pitch of an MSS ``vessel`` struct as an :class:`RaoTable` (our conventions)."""
    rao = _field(vessel, "motionRAO", "vessel")
    omega = np.atleast_1d(np.asarray(_field(rao, "w", "vessel.motionRAO"), float))
    speeds = np.atleast_1d(np.asarray(_field(vessel, "velocities", "vessel"), float))
    headings_mss = np.degrees(np.atleast_1d(np.asarray(_field(vessel, "headings", "vessel"),
                                                       float)))
    heave = -mss_complex_rao(vessel, MSS_HEAVE)  # z down -> z up
    pitch = -mss_complex_rao(vessel, MSS_PITCH)  # bow-up (about starboard y) -> bow-down
    if heave.shape[:2] != (omega.size, headings_mss.size):
        raise ValueError(
            f"MSS vessel file: RAO tables are {heave.shape[0]} x {heave.shape[1]} but there are "
            f"{omega.size} frequencies and {headings_mss.size} headings"
        )
    # head seas (MSS 180 deg) to beam seas (MSS 90 deg), as beta = 180 - heading
    h = np.mod(np.round(headings_mss, 6), 360.0)
    keep = np.flatnonzero((h >= 90.0 - 1e-6) & (h <= MSS_HEAD_SEAS_DEG + 1e-6))
    beta = MSS_HEAD_SEAS_DEG - h[keep]
    if beta.size == 0 or beta.min() > 1e-6:
        raise ValueError("MSS vessel file has no head-seas (180 deg) RAOs")
    ib = keep[np.argsort(beta)]
    beta = np.sort(beta)
    iw = np.argsort(omega)
    iv = np.argsort(speeds)
    heave = heave[np.ix_(iw, ib, iv)].transpose(0, 2, 1)  # -> (omega, speed, heading)
    pitch = pitch[np.ix_(iw, ib, iv)].transpose(0, 2, 1)
    if not (np.all(np.isfinite(heave)) and np.all(np.isfinite(pitch))):
        raise ValueError("MSS vessel file: heave/pitch RAOs contain NaN or infinite values")
    length = None
    main = getattr(vessel, "main", None)
    if main is not None and hasattr(main, "Lpp"):
        length = float(main.Lpp)
    return RaoTable(omega[iw], speeds[iv], beta, heave, pitch, name=name, length_m=length)


def convert_mss(path, name: str | None = None) -> RaoTable:
    """Read an MSS vessel ``.mat`` file (ShipX/VERES RAOs) into an :class:`RaoTable`.

    Heave (m/m, z up) and pitch (rad/m, bow-down) at the CG, phases relative to the wave at the
    CG in the e^{i w_e t} convention, beta = 0 (head seas) .. 90 deg (beam seas), every speed of
    the file.  ``name`` defaults to the file's stem; ``length_m`` is ``vessel.main.Lpp``.
    """
    path = Path(path)
    return convert_mss_vessel(load_mss_vessel(path), name=name or path.stem)


def convert_mss_file(src, dst, name: str | None = None) -> RaoTable:
    """Convert MSS ``src`` (.mat) to the RAO CSV ``dst``; returns the table written."""
    src = Path(src)
    table = convert_mss(src, name=name)
    comments = {
        "source": f"MSS toolbox vessel file {src.name} (ShipX/VERES motion RAOs), converted by "
                  "ship_motion_predictor.physics.mss_rao: heave and pitch sign-flipped to REP-103, "
                  "beta = 180 deg - MSS heading",
    }
    write_rao_csv(table, dst, comments=comments)
    return table
