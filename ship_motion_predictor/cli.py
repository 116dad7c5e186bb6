"""``ship-motion-predictor`` command line (placeholder, filled in by the foundation issue)."""
import sys


def main(argv=None):
    print("not yet", file=sys.stderr)
    return 2
