"""Flat layouts from field tables: every offset of a flat array derived from ``((name, shape or length), ...)``."""

from __future__ import annotations

import numpy as np


def offsets(fields) -> tuple[dict[str, int], int]:
    """Offsets of a flat layout from its field table ``((name, shape or length), ...)``, and its total size."""
    out, size = {}, 0
    for name, shape in fields:
        out[name] = size
        size += int(np.prod(shape, dtype=int))
    return out, size
