"""MSS (ShipX/VERES) S175 RAOs -> RaoTable: conventions checked against physics, CSV round trip."""

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from ship_motion_predictor.physics.mss_rao import convert_mss, convert_mss_file
from ship_motion_predictor.physics.transfer_function import (
    ClosedFormShip,
    OutOfTableError,
    read_rao_csv,
)

MAT = Path(__file__).resolve().parents[1] / "data" / "s175_shipx.mat"
G_MSS = 9.81  # vessel.main.g of the file


@pytest.fixture(scope="module")
def table():
    return convert_mss(MAT)


@pytest.fixture(scope="module")
def vessel():
    return scipy.io.loadmat(MAT, squeeze_me=True, struct_as_record=False)["vessel"]


def s175_closed_form():
    return ClosedFormShip(name="s175", length_m=175.0, beam_m=25.4, draft_m=9.5,
                          block_coefficient=0.569, pitch_gyradius_m=0.25 * 175.0)


def wrap_deg(x):
    return (np.asarray(x) + 180.0) % 360.0 - 180.0


def test_grid_and_particulars(table, vessel):
    assert table.omega.size == 36 and np.all(np.diff(table.omega) > 0)
    np.testing.assert_allclose(table.omega, vessel.motionRAO.w)
    np.testing.assert_allclose(table.speed_m_s, vessel.velocities)
    np.testing.assert_allclose(table.heading_deg, np.arange(0.0, 91.0, 10.0))
    assert table.heave.shape == table.pitch_table.shape == (36, 5, 10)
    assert table.length_m == 175.0
    assert table.name == "s175_shipx"
    # only the filled speed slots were taken (read_veres_TF pads to 10 with zeros)
    assert np.all(np.abs(table.pitch_table[:, :, 0]) > 0)


def test_head_seas_long_waves_ride_the_wave(table):
    """Lowest frequency, head seas, every speed: heave = eta, pitch = -d(eta)/dx = -i k eta."""
    w = table.omega[0]
    k = w**2 / G_MSS
    for j, v in enumerate(table.speed_m_s):
        h, p = table.heave[0, j, 0], table.pitch_table[0, j, 0]
        assert abs(abs(h) - 1.0) < 0.01, v
        assert abs(np.angle(h)) < 0.01, v  # z up: in phase with the wave, not pi off
        assert abs(abs(p) / k - 1.0) < 0.05, v  # rad/m (deg/m would give 0.018)
        assert abs(np.degrees(np.angle(p)) + 90.0) < 2.0, v  # bow-down on the rising slope
    # the next frequency still follows the same limit
    k1 = table.omega[1] ** 2 / G_MSS
    p1 = table.pitch_table[1, :, 0]
    assert np.all(np.abs(np.abs(p1) / k1 - 1.0) < 0.1)
    assert np.all(np.abs(wrap_deg(np.degrees(np.angle(p1)) + 90.0)) < 5.0)


def test_pitch_lags_at_resonance(table):
    """A damped response lags its forcing: in e^{+i w t} the peak pitch phase is below -90 deg.

    This separates the time conventions: the complex-conjugate reading of the same file would put
    the peak between -90 and 0 deg (or, without the sign flip, between 90 and 180 deg).
    """
    for j, v in enumerate(table.speed_m_s):
        p = table.pitch_table[:, j, 0]
        i = np.argmax(np.abs(p))
        assert 0.4 < table.omega[i] < 0.7, v
        assert -180.0 < np.degrees(np.angle(p[i])) < -95.0, v


def test_beam_seas_almost_no_pitch(table):
    k = table.omega**2 / G_MSS
    beam = np.abs(table.pitch_table[:, :, -1])  # beta = 90
    head = np.abs(table.pitch_table[:, :, 0])
    long_waves = table.omega <= 0.6
    assert np.all(beam[long_waves] / k[long_waves, None] < 0.03)
    # coupling through the fore-aft asymmetry only: well below the head-seas peak
    assert np.all(beam.max(axis=0) < 0.4 * head.max(axis=0))


def test_heave_beam_seas_long_waves(table):
    assert np.all(np.abs(table.heave[0, :, -1] - 1.0) < 0.01)


def test_exact_mapping_and_port_starboard_symmetry(table, vessel):
    """Table value = -(MSS amp e^{i phase}) at MSS heading 180 - beta, equally at 180 + beta."""
    heads = np.round(np.degrees(vessel.headings)).astype(int)
    n_v = vessel.velocities.size
    for dof, ours in ((2, table.heave), (4, table.pitch_table)):
        c = vessel.motionRAO.amp[dof] * np.exp(1j * vessel.motionRAO.phase[dof])
        for m, beta in enumerate(table.heading_deg.astype(int)):
            port = int(np.flatnonzero(heads == 180 - beta)[0])
            stbd = int(np.flatnonzero(heads == (180 + beta) % 360)[0])
            np.testing.assert_allclose(ours[:, :, m], -c[:, port, :n_v], rtol=1e-12)
            np.testing.assert_allclose(ours[:, :, m], -c[:, stbd, :n_v], rtol=1e-9, atol=1e-12)


def test_against_closed_form_near_pitch_peak(table):
    """ShipX S175 vs the Jensen-Mansour-Olsen closed form with S175 particulars, head seas.

    Measured (V m/s: peak-amplitude ratio closed/ShipX, worst phase difference where ShipX
    |pitch| >= 0.7 of its peak, difference at the ShipX peak): 0: 0.65, 12, 9 deg;
    2.57: 0.63, 9, 9 deg; 5.14: 0.67, 9, 5 deg; 7.72: 0.83, 30, 12 deg; 10.29: 0.95, 35, 27 deg.
    The closed form underestimates the slow-speed peak by about a third and is within 20 % at
    15-20 kn.
    """
    cf = s175_closed_form()
    w = table.omega
    for j, v in enumerate(table.speed_m_s):
        p = table.pitch_table[:, j, 0]
        _, pc = cf.response(w, v, 0.0)
        ratio = np.abs(pc).max() / np.abs(p).max()
        near = np.abs(p) >= 0.7 * np.abs(p).max()
        dphi = np.abs(wrap_deg(np.degrees(np.angle(pc[near]) - np.angle(p[near]))))
        i = np.argmax(np.abs(p))
        assert abs(wrap_deg(np.degrees(np.angle(pc[i]) - np.angle(p[i])))) < 30.0, v
        assert dphi.max() < 45.0, v
        assert 0.6 < ratio < 1.3, v
        if v > 7.0:  # 15 and 20 kn
            assert abs(ratio - 1.0) < 0.3, v
        assert abs(w[np.argmax(np.abs(pc))] - w[i]) < 0.1, v


def test_csv_round_trip(table, tmp_path):
    out = tmp_path / "s175.csv"
    written = convert_mss_file(MAT, out)
    head = [line for line in out.read_text().splitlines() if line.startswith("#")]
    assert head[0] == "# name: s175_shipx"
    assert "# length_m: 175" in head
    assert any(line.startswith("# source: MSS toolbox vessel file s175_shipx.mat") for line in head)
    back = read_rao_csv(out)
    assert back.name == "s175_shipx" and back.length_m == 175.0
    for a, b in ((written, back), (table, back)):
        np.testing.assert_allclose(b.omega, a.omega, rtol=1e-9)
        np.testing.assert_allclose(b.speed_m_s, a.speed_m_s, rtol=1e-9)
        np.testing.assert_allclose(b.heading_deg, a.heading_deg, rtol=1e-9)
        np.testing.assert_allclose(b.heave, a.heave, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(b.pitch_table, a.pitch_table, rtol=1e-8, atol=1e-12)


def test_interpolation_off_grid(table, vessel, tmp_path):
    """omega 0.56 rad/s, V 6 m/s, beta 25 deg, against trilinear interpolation done by hand."""
    w, v, beta = 0.56, 6.0, 25.0
    ws, vs = vessel.motionRAO.w, vessel.velocities
    i = int(np.searchsorted(ws, w)) - 1
    j = int(np.searchsorted(vs, v)) - 1
    fw = (w - ws[i]) / (ws[i + 1] - ws[i])
    fv = (v - vs[j]) / (vs[j + 1] - vs[j])
    heads = np.round(np.degrees(vessel.headings)).astype(int)
    m20, m30 = (int(np.flatnonzero(heads == h)[0]) for h in (160, 150))  # beta 20, 30
    expected = []
    for dof in (2, 4):
        c = -vessel.motionRAO.amp[dof] * np.exp(1j * vessel.motionRAO.phase[dof])
        acc = 0j
        for ii, a in ((i, 1 - fw), (i + 1, fw)):
            for jj, b in ((j, 1 - fv), (j + 1, fv)):
                for mm, d in ((m20, 0.5), (m30, 0.5)):
                    acc += a * b * d * c[ii, mm, jj]
        expected.append(acc)
    heave, pitch = table.response(w, v, np.radians(beta))
    assert heave == pytest.approx(expected[0], rel=1e-12)
    assert pitch == pytest.approx(expected[1], rel=1e-12)
    # from the CSV too, and the value lies between its grid neighbours in amplitude
    out = tmp_path / "s175.csv"
    convert_mss_file(MAT, out)
    h2, p2 = read_rao_csv(out).response(w, v, np.radians(beta))
    assert h2 == pytest.approx(expected[0], rel=1e-7)
    assert p2 == pytest.approx(expected[1], rel=1e-7)
    corners = np.abs(table.pitch_table[i:i + 2, j:j + 2, 2:4])
    assert corners.min() <= abs(pitch) <= corners.max()
    with pytest.raises(OutOfTableError):
        table.response(w, v, np.radians(120.0))  # beyond beam seas: not converted
    with pytest.raises(OutOfTableError):
        table.response(4.0, v, 0.0)


def test_not_an_mss_file(tmp_path):
    bad = tmp_path / "other.mat"
    scipy.io.savemat(bad, {"x": np.arange(3.0)})
    with pytest.raises(ValueError, match="not an MSS vessel file"):
        convert_mss(bad)
    with pytest.raises(ValueError, match="cannot read"):
        convert_mss(tmp_path / "missing.mat")
    text = tmp_path / "text.mat"
    text.write_text("omega,heave\n1,2\n")
    with pytest.raises(ValueError, match="cannot read"):
        convert_mss(text)
