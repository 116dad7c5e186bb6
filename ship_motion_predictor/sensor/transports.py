"""Device inputs of the wave-probe driver (pure Python, no rclpy).

:class:`UdpReader` / :class:`SerialReader` read a device on a thread and hand every chunk of
bytes with its receive time to a callback; :class:`LineInput` cuts the bytes into lines, parses
and counts them (:mod:`.sensor_lines`), checks the CSV times and stamps the readings.
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass

from ..stamps import StampGuard
from .sensor_lines import LineAssembler, LineParser, Reading

#: CSV time checks, counted like the predictor's input stamps
STAMP_REASONS = ("bad_stamp", "stamp_outliers", "stamp_jumps", "backwards", "repeated")
MAX_TIME_S = 2.0 ** 31  #: builtin_interfaces/Time.sec is an int32: later times are absurd


@dataclass(frozen=True)
class RangeSample:
    stamp_ns: int
    range_m: float


class LineInput:
    """Device bytes -> :class:`RangeSample` list.  The stamp is the receive time, or the CSV
    time (s since the epoch) when ``csv_time_absolute``; counts survive :meth:`configure`.

    CSV times are checked before either stamp is used: outside [0, 2^31) s is ``bad_stamp``;
    one far from the stream (:class:`~ship_motion_predictor.stamps.StampGuard` against the
    receive clock, ``max_jump_s``) is held as a ``stamp_outliers`` and never the reference
    (five consistent ones are a ``stamp_jumps``: released); a time equal to or before the
    last one passed on is ``repeated`` / ``backwards``.  All of them are dropped.
    """

    def __init__(self, fmt: str, min_range_m: float, max_range_m: float,
                 csv_time_absolute: bool = False, max_jump_s: float = 10.0):
        self.parser = LineParser(fmt, min_range_m, max_range_m)
        self.assembler = LineAssembler()
        self.csv_time_absolute = csv_time_absolute
        self.times = StampGuard(max_jump_s)
        self.time_counts = dict.fromkeys(STAMP_REASONS, 0)
        self._last_time: float | None = None

    def configure(self, fmt: str, min_range_m: float, max_range_m: float,
                  csv_time_absolute: bool) -> None:
        old = self.parser.counts
        self.parser = LineParser(fmt, min_range_m, max_range_m)
        for k, v in old.items():
            self.parser.counts[k] += v
        if csv_time_absolute != self.csv_time_absolute:
            self.times.reset()  # another time base: the CSV times start afresh
            self._last_time = None
        self.csv_time_absolute = csv_time_absolute

    def feed(self, data: bytes, receive_ns: int, end_of_lines: bool) -> list[RangeSample]:
        """``end_of_lines``: the chunk ends its last line (a datagram)."""
        lines = self.assembler.feed(data)
        if end_of_lines:
            lines += self.assembler.flush()
        out = []
        for raw in lines:
            reading = self.parser.feed(raw)
            if reading is None:
                continue
            if reading.time_s is None:
                out.append(RangeSample(receive_ns, reading.range_m))
            else:
                out += self._timed(reading, receive_ns)
        return out

    def _timed(self, reading: Reading, receive_ns: int) -> list[RangeSample]:
        """A CSV reading through the time checks (``receive_ns`` 0 = no clock yet)."""
        t = reading.time_s
        if not 0.0 <= t < MAX_TIME_S:
            self._reject("bad_stamp", f"CSV time {t:g} s is not a time since the epoch")
            return []
        now = receive_ns * 1e-9 if receive_ns > 0 else None
        jumps = self.times.jumps
        held = self.times.admit(t, now, (reading, receive_ns))
        if not held:
            self._reject("stamp_outliers", f"CSV time {t:.3f} s is far from the stream's "
                         f"{self.times.expected(now):.3f} s")
            return []
        if self.times.jumps != jumps:  # the stream's time really jumped
            self.time_counts["stamp_jumps"] += 1
            self._last_time = None
        out = []
        for r, rx_ns in held:
            last = self._last_time
            if last is not None and r.time_s <= last:
                reason = "repeated" if r.time_s == last else "backwards"
                self._reject(reason, f"CSV time {r.time_s:.6f} s after {last:.6f} s")
                continue
            self._last_time = r.time_s
            stamp = int(round(r.time_s * 1e9)) if self.csv_time_absolute else rx_ns
            out.append(RangeSample(stamp, r.range_m))
        return out

    def _reject(self, reason: str, detail: str) -> None:
        self.time_counts[reason] += 1
        self.parser.last_error = f"{reason}: {detail}"

    @property
    def counts(self) -> dict:
        """Lines by outcome: ``ok`` (parsed), ``skipped``, every rejection reason of the
        parser and of the CSV time checks (``STAMP_REASONS``)."""
        counts = dict(self.parser.counts)
        counts["too_long"] = counts.get("too_long", 0) + self.assembler.too_long
        counts.update(self.time_counts)
        return counts

    @property
    def last_error(self) -> str:
        """The latest rejection (parser or time checks)."""
        return self.parser.last_error


class DeviceReader:
    """Reads a device on a thread until :meth:`stop`: every chunk of bytes goes to
    ``on_data(data, receive_ns, end_of_lines)``; an open or read failure to ``on_error(text)``,
    then the device is opened again after a pause."""

    end_of_lines = False  #: a chunk always ends a line (datagrams)
    errors: tuple = (OSError,)

    def __init__(self, label: str, on_data: Callable[[bytes, int, bool], None],
                 on_error: Callable[[str], None], clock_ns: Callable[[], int]):
        self.label = label
        self.is_open = False
        self._on_data, self._on_error, self._clock_ns = on_data, on_error, clock_ns
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name=label)

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> bool:
        """Stop and join; True when the thread has ended."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                handle = self._open()
            except self.errors + (ValueError,) as exc:
                self._on_error(f"{self.label}: open failed: {exc}")
                self._stop.wait(1.0)
                continue
            self.is_open = True
            try:
                while not self._stop.is_set():
                    data = self._read(handle)
                    if data:
                        self._on_data(data, self._clock_ns(), self.end_of_lines)
            except self.errors as exc:
                self._on_error(f"{self.label}: read failed: {exc}")
                self._stop.wait(0.5)
            finally:
                self.is_open = False
                handle.close()

    def _open(self):
        raise NotImplementedError

    def _read(self, handle) -> bytes | None:
        raise NotImplementedError


class UdpReader(DeviceReader):
    """Datagrams received on ``host:port`` (IPv4); each datagram ends its lines."""

    end_of_lines = True

    def __init__(self, host: str, port: int, on_data, on_error, clock_ns):
        super().__init__(f"udp {host}:{port}", on_data, on_error, clock_ns)
        self.host, self.port = host, int(port)

    def _open(self):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((self.host, self.port))
            sock.settimeout(0.1)
        except OSError:
            sock.close()
            raise
        return sock

    def _read(self, sock) -> bytes | None:
        try:
            return sock.recvfrom(65535)[0]
        except TimeoutError:
            return None


class SerialReader(DeviceReader):
    """Bytes read from a serial port (pyserial) at ``baud``."""

    def __init__(self, port: str, baud: int, on_data, on_error, clock_ns):
        super().__init__(f"serial {port}", on_data, on_error, clock_ns)
        self.port, self.baud = port, int(baud)
        import serial  # pyserial, only needed in serial mode

        self._serial = serial
        self.errors = (serial.SerialException, OSError)

    def _open(self):
        return self._serial.Serial(self.port, self.baud, timeout=0.1)

    def _read(self, dev) -> bytes | None:
        return dev.read(max(1, dev.in_waiting))
