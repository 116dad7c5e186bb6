"""A lossy, jittery UDP link in user space (pure Python), for the operations tests.

``python lossy_udp_relay.py --listen 127.0.0.1:10111 --target 127.0.0.1:10110 --drop 0.05
--max-delay-s 0.05 --seed 1``: every datagram received on ``--listen`` is dropped with
probability ``--drop`` or forwarded unchanged to ``--target`` after a uniform random delay in
[0, ``--max-delay-s``] (seeded), so datagrams may overtake each other.  Prints ``ready <host:port>``
once bound, and on SIGINT/SIGTERM one JSON line of counts (received, dropped, forwarded,
reordered, longest run of drops, delay statistics), exit code 0.
"""

from __future__ import annotations

import argparse
import heapq
import json
import random
import signal
import socket
import sys
import threading
import time


class LossyUdpRelay:
    """Drop with probability ``drop``, else forward after U(0, ``max_delay_s``) s."""

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], drop: float = 0.05,
                 max_delay_s: float = 0.05, seed: int = 1):
        self.target = target
        self.drop, self.max_delay_s = drop, max_delay_s
        self.rng = random.Random(seed)
        self.received = self.dropped = self.forwarded = self.reordered = 0
        self.drop_run = self.max_drop_run = 0  # consecutive drops
        self.delay_sum = 0.0
        self.delay_max = 0.0
        self._last_sent_seq = -1
        self._rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._rx.bind(listen)
        self._rx.settimeout(0.05)
        self.address = self._rx.getsockname()
        self._tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._queue: list[tuple[float, int, bytes]] = []  # (due, seq, payload), a heap
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=f, daemon=True)
                         for f in (self._receive, self._send)]
        for t in self._threads:
            t.start()

    def _receive(self):
        while not self._stop.is_set():
            try:
                data, _ = self._rx.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            seq = self.received
            self.received += 1
            if self.rng.random() < self.drop:
                self.dropped += 1
                self.drop_run += 1
                self.max_drop_run = max(self.max_drop_run, self.drop_run)
                continue
            self.drop_run = 0
            delay = self.rng.uniform(0.0, self.max_delay_s)
            self.delay_sum += delay
            self.delay_max = max(self.delay_max, delay)
            with self._cond:
                heapq.heappush(self._queue, (time.monotonic() + delay, seq, data))
                self._cond.notify()

    def _send(self):
        while not self._stop.is_set():
            with self._cond:
                if not self._queue:
                    self._cond.wait(0.05)
                    continue
                due, seq, data = self._queue[0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._cond.wait(wait)
                    continue
                heapq.heappop(self._queue)
            self._tx.sendto(data, self.target)
            self.forwarded += 1
            if seq < self._last_sent_seq:
                self.reordered += 1
            self._last_sent_seq = max(self._last_sent_seq, seq)

    def counts(self) -> dict:
        sent = self.received - self.dropped
        return {"received": self.received, "dropped": self.dropped,
                "forwarded": self.forwarded, "reordered": self.reordered,
                "max_consecutive_dropped": self.max_drop_run,
                "in_flight": len(self._queue),
                "delay_mean_s": self.delay_sum / sent if sent else 0.0,
                "delay_max_s": self.delay_max}

    def close(self):
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        self._rx.close()
        self._tx.close()


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--listen", type=_address, required=True, metavar="HOST:PORT")
    p.add_argument("--target", type=_address, required=True, metavar="HOST:PORT")
    p.add_argument("--drop", type=float, default=0.05)
    p.add_argument("--max-delay-s", type=float, default=0.05)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    relay = LossyUdpRelay(a.listen, a.target, a.drop, a.max_delay_s, a.seed)
    print(f"ready {relay.address[0]}:{relay.address[1]}", flush=True)
    while not stop.wait(0.2):
        pass
    relay.close()
    print(json.dumps(relay.counts()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
