"""Strict JSON for the command line's ``--json`` outputs: NaN and infinities become ``null``
(JSON has no NaN), numpy scalars and arrays become numbers and lists."""

from __future__ import annotations

import json
import math

import numpy as np


def finite_or_none(value):
    """``value`` with every non-finite float (NaN, +-inf) replaced by None, recursively."""
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite_or_none(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value, **kw) -> str:
    """``json.dumps`` that never writes NaN (``allow_nan=False`` after :func:`finite_or_none`)."""
    return json.dumps(finite_or_none(value), allow_nan=False, **kw)
