"""Strict-JSON conversion: NaN becomes null, +-inf the strings "inf"/"-inf", numpy scalars floats; and back."""

from __future__ import annotations

import math

import numpy as np


def json_safe(obj):
    """A copy of ``obj`` that ``json.dumps(..., allow_nan=False)`` accepts."""
    if isinstance(obj, (np.floating, np.integer)):
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else (None if math.isnan(obj) else ("inf" if obj > 0 else "-inf"))
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def revive(obj):
    """Undo :func:`json_safe`'s strings for infinities (``"inf"``, ``"-inf"`` become floats again).

    NaN stays ``None``: strict JSON cannot tell it from a missing value.
    """
    if obj in ("inf", "-inf"):
        return float(obj)
    if isinstance(obj, dict):
        return {k: revive(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [revive(v) for v in obj]
    return obj
