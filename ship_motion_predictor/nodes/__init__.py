"""Thin rclpy nodes around the pure core. Each module has a ``main()`` used by ros2 run."""

import signal
import sys

__all__ = ["EARLY_SIGNALS"]

#: SIGINT/SIGTERM received while a node process is still importing (``common.run_node`` then
#: exits 0 at once instead of a KeyboardInterrupt traceback or death by SIGTERM)
EARLY_SIGNALS: list = []

if sys.argv[:1] == ["-m"]:  # being located by `python -m ship_motion_predictor.nodes.<exe>`
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, lambda signum, _frame: EARLY_SIGNALS.append(signum))
