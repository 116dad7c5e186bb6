import math

import numpy as np
import pytest

from ship_motion_predictor.physics.transfer_function import (
    RAO_COLUMNS,
    OutOfTableError,
    forrestal,
    load_transfer_function,
    read_rao_csv,
    tabulate,
    write_rao_csv,
)

G = 9.80665


def test_long_waves_ride_and_follow_the_slope():
    tf = forrestal()
    w = np.array([0.05, 0.08])
    heave, pitch = tf.response(w, 10.0, 0.0)
    np.testing.assert_allclose(heave, 1.0, atol=0.02)
    k = w**2 / G
    np.testing.assert_allclose(np.abs(pitch), k, rtol=0.05)
    np.testing.assert_allclose(np.angle(pitch), -math.pi / 2, atol=0.05)  # theta = -d eta/dx


def test_beam_seas_do_not_pitch_and_speed_shifts_resonance():
    tf = forrestal()
    w = np.linspace(0.2, 1.2, 50)
    assert np.abs(tf.pitch(w, 10.0, math.pi / 2)).max() < 1e-9
    peak = np.abs(tf.pitch(w, 10.0, 0.0)).max()
    assert math.radians(0.3) < peak < math.radians(1.2)  # deg per m of wave amplitude, carrier


def test_rao_table_round_trip_and_interpolation(tmp_path):
    tf = forrestal()
    omega = np.linspace(0.1, 1.5, 57)
    table = tabulate(tf, omega, [0.0, 5.0, 10.0, 15.0], [0.0, 30.0, 60.0, 90.0])
    path = tmp_path / "rao.csv"
    write_rao_csv(table, path)
    back = read_rao_csv(path)
    assert back.length_m == pytest.approx(301.8)
    np.testing.assert_allclose(back.pitch_table, table.pitch_table, rtol=1e-8, atol=1e-12)
    # on-grid equals the source, off-grid is close to it (linear interpolation)
    h, p = back.response(omega[10], 10.0, math.radians(30))
    assert p == pytest.approx(tf.pitch(omega[10], 10.0, math.radians(30)), rel=1e-7)
    w_off = 0.5 * (omega[11] + omega[12])
    _, p_off = back.response(w_off, 7.5, math.radians(15))
    assert abs(p_off - tf.pitch(w_off, 7.5, math.radians(15))) < 0.05 * abs(p_off)
    assert load_transfer_function(rao_path=path).name == "forrestal"


def test_rao_table_errors(tmp_path):
    tf = forrestal()
    table = tabulate(tf, np.linspace(0.2, 1.2, 11), [5.0, 10.0], [0.0, 45.0])
    with pytest.raises(OutOfTableError, match="speed 12 m/s is outside"):
        table.response(0.5, 12.0, 0.0)
    with pytest.raises(OutOfTableError, match="heading"):
        table.response(0.5, 6.0, math.radians(60))
    with pytest.raises(OutOfTableError, match="wave frequency"):
        table.response(2.0, 6.0, 0.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("omega_rad_s,speed_m_s\n0.1,0\n")
    with pytest.raises(ValueError, match="lacks column"):
        read_rao_csv(bad)
    with pytest.raises(ValueError, match="unknown ship"):
        load_transfer_function("nimitz")


@pytest.mark.parametrize("header, row, message", [
    ("# length_m: nan", "", "header length_m must be a finite length > 0 m, not 'nan'"),
    ("# length_m: -175", "", "header length_m must be a finite length > 0 m, not '-175'"),
    ("# length_m: inf", "", "length_m"),
    ("# length_m: 0", "", "length_m"),
    ("# length_m: ten", "", "length_m"),
    ("", "-0.3,0,0,1,0,0.001,0\n", "omega_rad_s must be > 0"),
    ("", "0.9,-5,0,1,0,0.001,0\n", "speed_m_s must be >= 0"),
    ("", "0.9,0,0,-1,0,0.001,0\n", "heave_amp_m_per_m must be >= 0"),
    ("", "", None),
])
def test_rao_header_and_values_checked(tmp_path, header, row, message):
    """The header's length_m (it sets the default probe position: L/2 + 50 ft) is checked
    like the columns: finite and > 0, else one line naming the file and the key."""
    path = tmp_path / "table.csv"
    path.write_text(f"{header}\n" + ",".join(RAO_COLUMNS) + "\n"
                    "0.3,0,0,1,0,0.001,-1.5\n0.6,0,0,0.9,0,0.004,-1.6\n" + row)
    if message is None:
        assert read_rao_csv(path).length_m is None
        return
    with pytest.raises(ValueError, match="table.csv") as exc:
        read_rao_csv(path)
    assert message in str(exc.value) and len(str(exc.value).splitlines()) == 1


def test_box_ship_with_forrestal_particulars_is_forrestal():
    from ship_motion_predictor.physics.transfer_function import closed_form_ship

    box = load_transfer_function("box", particulars={"length_m": 301.8, "beam_m": 39.4,
                                                     "draft_m": 11.3, "block_coefficient": 0.60})
    assert box.name == "box" and box.length_m == 301.8
    assert box.pitch_gyradius_m == pytest.approx(0.25 * 301.8)
    w = np.linspace(0.05, 3.0, 200)
    for speed, beta in ((0.0, 0.0), (10.3, 0.0), (10.3, math.radians(40))):
        for a, b in zip(box.response(w, speed, beta), forrestal().response(w, speed, beta)):
            np.testing.assert_array_equal(a, b)
    assert closed_form_ship(301.8, 39.4, 11.3, 0.6, name="forrestal") == forrestal()


def test_box_ship_physics_froude_scaling_and_s175_against_shipx():
    from ship_motion_predictor.physics.transfer_function import closed_form_ship

    # Froude similarity: lengths x s, frequencies / sqrt(s), speed x sqrt(s) -> the same heave
    # (m/m) and pitch (rad/m) x 1/s (pitch per metre of wave amplitude)
    s175 = closed_form_ship(175.0, 25.4, 9.5, 0.569)
    s = 2.0
    big = closed_form_ship(175.0 * s, 25.4 * s, 9.5 * s, 0.569)
    w = np.linspace(0.1, 2.0, 80)
    h1, p1 = s175.response(w, 8.0, 0.3)
    h2, p2 = big.response(w / math.sqrt(s), 8.0 * math.sqrt(s), 0.3)
    np.testing.assert_allclose(h2, h1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p2 * s, p1, rtol=1e-9, atol=1e-12)
    # long waves: the hull rides them and follows the slope
    wl = np.array([0.03, 0.05])
    h, p = s175.response(wl, 10.0, 0.0)
    np.testing.assert_allclose(h, 1.0, atol=0.02)
    np.testing.assert_allclose(np.abs(p), wl**2 / G, rtol=0.05)
    # against ShipX (the MSS S175) at 20 kn head seas: peak within 20 % in amplitude and in
    # frequency (JMO 2004 state 10-20 % near resonance); at zero speed the closed form is low
    import pathlib
    import tempfile

    from ship_motion_predictor.physics.mss_rao import convert_mss_file

    data = pathlib.Path(__file__).resolve().parent.parent / "data" / "s175_shipx.mat"
    with tempfile.TemporaryDirectory() as d:
        shipx = convert_mss_file(data, pathlib.Path(d) / "s175.csv")
    w = np.linspace(0.2, 1.5, 300)
    pb, px = np.abs(s175.pitch(w, 10.28889, 0.0)), np.abs(shipx.pitch(w, 10.28889, 0.0))
    assert 0.8 < pb.max() / px.max() < 1.2
    assert abs(w[pb.argmax()] / w[px.argmax()] - 1.0) < 0.2
    assert np.abs(s175.pitch(w, 0.0, 0.0)).max() < np.abs(shipx.pitch(w, 0.0, 0.0)).max()


@pytest.mark.parametrize("particulars, message", [
    ({"length_m": 175.0, "beam_m": 25.4, "draft_m": 9.5}, "block_coefficient"),
    ({"length_m": 175.0, "beam_m": 25.4, "draft_m": 9.5, "block_coefficient": 1.2}, "(0, 1]"),
    ({"length_m": -175.0, "beam_m": 25.4, "draft_m": 9.5, "block_coefficient": 0.5}, "> 0"),
    ({"length_m": math.inf, "beam_m": 25.4, "draft_m": 9.5, "block_coefficient": 0.5}, "> 0"),
    ({"length_m": 175.0, "beam_m": 200.0, "draft_m": 9.5, "block_coefficient": 0.5}, "beam"),
    ({"length_m": 175.0, "beam_m": 25.4, "draft_m": 30.0, "block_coefficient": 0.5}, "draft"),
    ({"length_m": 175.0, "beam_m": 25.4, "draft_m": 9.5, "block_coefficient": 0.5,
      "depth_m": 3.0}, "unknown"),
])
def test_box_ship_rejects_unphysical_or_missing_particulars(particulars, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("]", r"\]")):
        load_transfer_function("box", particulars=particulars)


def test_particulars_only_with_box():
    with pytest.raises(ValueError, match="box"):
        load_transfer_function("forrestal", particulars={"length_m": 175.0})
    with pytest.raises(ValueError, match="box"):
        load_transfer_function("carrier")


def test_cli_box_ship_simulate_evaluate_kernel(tmp_path, capsys):
    from ship_motion_predictor.app.cli import main
    from ship_motion_predictor.bags.trial_bags import read_metadata

    hull = ["--ship", "box", "--length-m", "175", "--beam-m", "25.4", "--draft-m", "9.5",
            "--block-coefficient", "0.569"]
    bag = tmp_path / "box.mcap"
    assert main(["simulate", "--out", str(bag), "--duration-s", "60", *hull]) == 0
    meta = read_metadata(bag)
    assert meta["ship"] == "box" and float(meta["beam_m"]) == 25.4
    capsys.readouterr()
    assert main(["kernel", *hull]) == 0
    assert "kernel: box" in capsys.readouterr().out
    assert main(["evaluate", str(bag), "--horizons", "0", "--json"]) == 0  # ship from the bag
    assert '"ship": "box"' in capsys.readouterr().out
    for bad, message in ((hull[:4], "--ship box needs --beam-m"),
                         (["--beam-m", "25"], "--beam-m: only with --ship box"),
                         (hull[:-1] + ["1.5"], "outside (0, 1]"),
                         (hull[:7] + ["30"] + hull[8:], "draft 30 m")):
        try:
            rc = main(["kernel", *bad])
        except SystemExit as exc:  # argparse's own errors
            rc = exc.code
        assert rc == 2
        assert message in capsys.readouterr().err
