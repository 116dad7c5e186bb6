"""NMEA 0183 DBT/DPT and time,range CSV parsing: good lines, every rejection reason."""

import math

import pytest

from ship_motion_predictor.sensor.sensor_lines import (
    LineAssembler,
    LineError,
    LineParser,
    nmea_checksum,
    parse_csv,
    parse_nmea,
)


def sentence(body: str) -> str:
    return f"${body}*{nmea_checksum(body):02X}"


def bad_sentence(body: str) -> str:
    return f"${body}*{nmea_checksum(body) ^ 0x5A:02X}"


def test_checksum_known_sentence():
    # a published example sentence: $SDDBT,7.8,f,2.4,M,1.3,F*0D
    assert nmea_checksum("SDDBT,7.8,f,2.4,M,1.3,F") == 0x0D
    r = parse_nmea("$SDDBT,7.8,f,2.4,M,1.3,F*0D\r\n")
    assert (r.range_m, r.sentence, r.talker) == (2.4, "DBT", "SD")


@pytest.mark.parametrize("talker", ["SD", "II", "YX", "GP"])
def test_dbt_any_talker_uses_metres_field(talker):
    r = parse_nmea(sentence(f"{talker}DBT,56.8,f,17.32,M,9.47,F"))
    assert r.range_m == pytest.approx(17.32) and r.talker == talker


def test_dpt_depth_plus_offset_and_scale():
    assert parse_nmea(sentence("SDDPT,17.5,0.25")).range_m == pytest.approx(17.75)
    assert parse_nmea(sentence("SDDPT,17.5,-0.5,50")).range_m == pytest.approx(17.0)
    assert parse_nmea(sentence("SDDPT,17.5,")).range_m == pytest.approx(17.5)
    with pytest.raises(LineError) as e:
        parse_nmea(sentence("SDDPT,60.0,0.0,50"))
    assert e.value.reason == "out_of_range"


def test_lowercase_checksum_accepted():
    s = sentence("SDDPT,3.5,0.0").lower()
    assert parse_nmea("$SDDPT,3.5,0.0*" + s[-2:]).range_m == 3.5


@pytest.mark.parametrize("line,reason", [
    (bad_sentence("SDDBT,56.8,f,17.32,M,9.47,F"), "bad_checksum"),
    ("$SDDBT,56.8,f,17.32,M,9.47,F", "missing_checksum"),
    ("SDDBT,56.8,f,17.32,M,9.47,F*00", "malformed"),
    ("$SDDBT,56.8,f,17.32,M,9.47,F*0G", "malformed"),
    (sentence("SDDBT,56.8,f,,M,9.47,F"), "malformed"),  # no metres value
    (sentence("SDDBT,56.8,f,17.3,X,9.47,F"), "malformed"),  # wrong unit
    (sentence("SDDBT,56.8,f,17.3"), "malformed"),  # truncated
    (sentence("SDDBT,56.8,f,nan,M,9.47,F"), "malformed"),
    (sentence("SDDBT,56.8,f,inf,M,9.47,F"), "malformed"),
    (sentence("SDDPT,abc,0.0"), "malformed"),
    (sentence("SDDPT,1,2,3,4"), "malformed"),
    (sentence("sdDBT,56.8,f,17.32,M,9.47,F"), "malformed"),  # bad address
    (sentence("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"),
     "unsupported_sentence"),
    ("garbage", "malformed"),
])
def test_nmea_rejections(line, reason):
    with pytest.raises(LineError) as e:
        parse_nmea(line)
    assert e.value.reason == reason


def test_csv():
    r = parse_csv(" 12.5 , 17.25\n")
    assert (r.time_s, r.range_m, r.sentence) == (12.5, 17.25, "CSV")
    for bad in ["12.5", "12.5,17,3", "a,1", "1,b", "1;2", "1,,"]:
        with pytest.raises(LineError) as e:
            parse_csv(bad)
        assert e.value.reason == "malformed"


def test_parser_counts_every_outcome_and_never_raises():
    p = LineParser("nmea", min_range_m=0.5, max_range_m=40.0)
    lines = [sentence("SDDBT,56.8,f,17.32,M,9.47,F"), sentence("IIDPT,17.0,0.5"),
             bad_sentence("SDDBT,56.8,f,17.32,M,9.47,F"), "$SDDBT,1,f,2,M,3,F", "junk",
             sentence("SDDPT,45.0,0.0"), sentence("SDDPT,0.1,0.0"), b"\xff\xfe", "",
             sentence("GPRMC,1,2"), sentence("SDDPT,5.0,0.0").encode()]
    got = [p.feed(x) for x in lines]
    ranges = [g.range_m for g in got if g is not None]
    assert ranges == pytest.approx([17.32, 17.5, 5.0])
    c = p.counts
    assert (c["ok"], c["bad_checksum"], c["missing_checksum"], c["malformed"],
            c["out_of_range"], c["not_ascii"], c["skipped"], c["unsupported_sentence"]) == \
        (3, 1, 1, 1, 2, 1, 1, 1)
    assert p.last_error.startswith("unsupported_sentence")


def test_csv_parser_skips_header_and_comments():
    p = LineParser("csv", max_range_m=30.0)
    out = [p.feed(x) for x in ["time,range", "# comment", "1.0,10.0", "2.0,31.0", "2.0,nan"]]
    assert [o.range_m for o in out if o] == [10.0]
    assert (p.counts["skipped"], p.counts["ok"], p.counts["out_of_range"],
            p.counts["malformed"]) == (2, 1, 1, 1)
    with pytest.raises(ValueError):
        LineParser("xml")
    with pytest.raises(ValueError):
        LineParser("csv", 5.0, 1.0)


def test_assembler_split_reads_and_terminators():
    a = LineAssembler(max_line=20)
    assert a.feed(b"1.0,2") == []
    assert a.feed(b".0\r") == [b"1.0,2.0"]
    assert a.feed(b"\n3,4\n5,6\r\n7") == [b"3,4", b"5,6"]
    assert a.flush() == [b"7"]
    assert a.feed(b"x" * 30) == [] and a.too_long == 1
    assert a.feed(b"yyy\n8,9\n") == [b"8,9"]  # rest of the long line discarded
    assert math.isclose(float(a.feed(b"10,11\n")[0].split(b",")[1]), 11.0)
