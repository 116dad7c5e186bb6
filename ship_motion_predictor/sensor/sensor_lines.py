"""Line formats of a wave range sensor read over UDP or a serial port (pure core, no rclpy).

Two documented formats, one reading per line (``\\r\\n``, ``\\n`` or ``\\r`` terminated):

NMEA 0183 (``fmt='nmea'``), checksum required: ``$ttSSS,f1,f2,...*hh`` where ``tt`` is any
two-character talker id (``SD`` sounder, ``II`` integrated instrument, ...), ``hh`` two hex
digits = XOR of every character between ``$`` and ``*``.

* ``$--DBT,<feet>,f,<metres>,M,<fathoms>,F*hh`` -- depth below transducer; the metres field is
  the range (the feet and fathoms fields are ignored, the metres field must be present with
  unit ``M``).
* ``$--DPT,<depth m>,<offset m>[,<max range m>]*hh`` -- range = depth + offset (an empty
  offset counts as 0); a reading beyond a given max range scale is out of range.

CSV (``fmt='csv'``): ``<time s>,<range m>``, e.g. ``1718000000.125,17.32``; blank lines, lines
starting with ``#`` and a ``time,range`` header are skipped without counting as errors.

Every rejected line raises ``LineError`` whose ``reason`` is one of ``REASONS``;
``LineParser`` counts readings and reasons and never raises.
"""

from __future__ import annotations

import dataclasses
import math
import re

REASONS = (
    "malformed",  # not a sentence / not two numbers / bad field
    "bad_checksum",  # *hh present and wrong
    "missing_checksum",  # NMEA sentence without *hh
    "unsupported_sentence",  # a valid NMEA sentence other than DBT/DPT
    "out_of_range",  # outside [min_range, max_range] or beyond the DPT max range scale
    "too_long",  # no line terminator within the line length limit
    "not_ascii",
)
SKIPPED = "skipped"  # blank, comment and header lines (not errors)

_ADDRESS = re.compile(r"^[A-Z0-9]{2}[A-Z]{3}$")
_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


class LineError(ValueError):
    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclasses.dataclass(frozen=True)
class Reading:
    range_m: float
    time_s: float | None = None  # the CSV time field; None for NMEA
    sentence: str = ""  # 'DBT', 'DPT' or 'CSV'
    talker: str = ""


def nmea_checksum(body: str) -> int:
    """XOR of the characters of ``body`` (the text between '$' and '*')."""
    c = 0
    for ch in body:
        c ^= ord(ch)
    return c


def _number(field: str, what: str, line: str) -> float:
    if not _NUMBER.match(field):
        raise LineError("malformed", f"{what} {field!r} is not a number in {line!r}")
    return float(field)


def parse_nmea(line: str) -> Reading:
    """One NMEA 0183 DBT/DPT sentence -> ``Reading`` (raises ``LineError``)."""
    text = line.strip()
    if not text.startswith("$"):
        raise LineError("malformed", f"not an NMEA sentence: {text[:40]!r}")
    star = text.rfind("*")
    if star < 0:
        raise LineError("missing_checksum", f"no *hh checksum in {text[:40]!r}")
    body, given = text[1:star], text[star + 1:]
    if not re.fullmatch(r"[0-9A-Fa-f]{2}", given):
        raise LineError("malformed", f"checksum field {given!r} is not two hex digits")
    if "$" in body or "*" in body:
        raise LineError("malformed", f"stray delimiter in {text[:40]!r}")
    want = nmea_checksum(body)
    if int(given, 16) != want:
        raise LineError("bad_checksum", f"checksum {given.upper()} != computed {want:02X}")
    fields = body.split(",")
    address = fields[0]
    if not _ADDRESS.match(address):
        raise LineError("malformed", f"address field {address!r} is not <talker><sentence>")
    talker, kind = address[:2], address[2:]
    if kind == "DBT":
        if len(fields) < 7:
            raise LineError("malformed", f"DBT needs 6 fields, got {len(fields) - 1}")
        if fields[4] != "M" or fields[3] == "":
            raise LineError("malformed", f"DBT without a metres field: {text!r}")
        return Reading(_number(fields[3], "DBT metres", text), None, kind, talker)
    if kind == "DPT":
        if len(fields) < 3 or len(fields) > 4:
            raise LineError("malformed", f"DPT needs 2 or 3 fields, got {len(fields) - 1}")
        depth = _number(fields[1], "DPT depth", text)
        offset = _number(fields[2], "DPT offset", text) if fields[2] else 0.0
        if len(fields) == 4 and fields[3]:
            scale = _number(fields[3], "DPT max range", text)
            if depth > scale:
                raise LineError("out_of_range", f"depth {depth} m beyond range scale {scale} m")
        return Reading(depth + offset, None, kind, talker)
    raise LineError("unsupported_sentence", f"{address} is not DBT or DPT")


def parse_csv(line: str) -> Reading:
    """One ``time,range`` line -> ``Reading`` (raises ``LineError``)."""
    fields = [f.strip() for f in line.strip().split(",")]
    if len(fields) != 2:
        raise LineError("malformed", f"expected 'time,range', got {line.strip()[:40]!r}")
    t = _number(fields[0], "time", line.strip())
    r = _number(fields[1], "range", line.strip())
    return Reading(r, t, "CSV", "")


def is_skippable(line: str, fmt: str) -> bool:
    s = line.strip()
    if not s:
        return True
    return fmt == "csv" and (s.startswith("#") or s.replace(" ", "").lower() == "time,range")


class LineParser:
    """Parse lines of one format with a range validity window; counts every outcome.

    ``feed(line) -> Reading | None``; ``counts`` maps 'ok', 'skipped' and each reason in
    ``REASONS`` to a count; ``last_error`` is the latest rejection text.
    """

    def __init__(self, fmt: str = "nmea", min_range_m: float = 0.0,
                 max_range_m: float = math.inf):
        if fmt not in ("nmea", "csv"):
            raise ValueError(f"line format must be 'nmea' or 'csv', got {fmt!r}")
        if not 0 <= min_range_m < max_range_m:
            raise ValueError(f"need 0 <= min_range_m < max_range_m, got {min_range_m}, "
                             f"{max_range_m}")
        self.fmt = fmt
        self.min_range_m = float(min_range_m)
        self.max_range_m = float(max_range_m)
        self.counts: dict[str, int] = dict.fromkeys(("ok", SKIPPED, *REASONS), 0)
        self.last_error = ""

    def reject(self, reason: str, detail: str) -> None:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        self.last_error = f"{reason}: {detail}"

    def feed(self, line) -> Reading | None:
        if isinstance(line, (bytes, bytearray)):
            try:
                line = bytes(line).decode("ascii")
            except UnicodeDecodeError:
                self.reject("not_ascii", f"non-ASCII bytes in {bytes(line)[:40]!r}")
                return None
        if is_skippable(line, self.fmt):
            self.counts[SKIPPED] += 1
            return None
        try:
            reading = parse_nmea(line) if self.fmt == "nmea" else parse_csv(line)
            if not math.isfinite(reading.range_m) or (
                    reading.time_s is not None and not math.isfinite(reading.time_s)):
                raise LineError("malformed", f"non-finite value in {line.strip()[:40]!r}")
            if not self.min_range_m <= reading.range_m <= self.max_range_m:
                raise LineError("out_of_range", f"range {reading.range_m} m outside "
                                f"[{self.min_range_m}, {self.max_range_m}] m")
        except LineError as exc:
            self.reject(exc.reason, exc.detail)
            return None
        self.counts["ok"] += 1
        return reading


class LineAssembler:
    """Reassemble a byte stream (serial reads, UDP datagrams) into lines.

    ``feed(data) -> list[bytes]`` returns every complete line (terminator stripped; ``\\r\\n``,
    ``\\n`` and ``\\r`` all end a line).  A partial line longer than ``max_line`` bytes is dropped
    and counted in ``too_long``.  ``flush()`` returns a pending partial line (end of a UDP
    datagram, which is a complete record even without a terminator).
    """

    def __init__(self, max_line: int = 256):
        self.max_line = int(max_line)
        self._buf = bytearray()
        self.too_long = 0
        self._discarding = False

    def feed(self, data: bytes) -> list[bytes]:
        out = []
        for part in re.split(rb"(\r\n|\n|\r)", bytes(data)):
            if part in (b"\r\n", b"\n", b"\r"):
                if self._discarding:
                    self._discarding = False
                elif self._buf:
                    out.append(bytes(self._buf))
                self._buf.clear()
                continue
            if self._discarding:
                continue
            self._buf += part
            if len(self._buf) > self.max_line:
                self.too_long += 1
                self._buf.clear()
                self._discarding = True
        return out

    def flush(self) -> list[bytes]:
        out = [bytes(self._buf)] if self._buf and not self._discarding else []
        self._buf.clear()
        self._discarding = False
        return out
