"""Strict JSON for what the evaluation writes (metrics.json, runlog.json, run_scenario's line),
and the one way it replaces a file: whole or not at all."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = ['dumps_json', 'write_atomic']


def _plain(v: Any) -> Any:
    """JSON's values: NaN and +-inf (no value) become null, numpy scalars Python numbers."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, bool | str) or v is None:
        return v
    if isinstance(v, int | float) or hasattr(v, '__float__'):
        f = float(v)
        if not math.isfinite(f):
            return None
        return int(v) if isinstance(v, int) else f
    return str(v)


def dumps_json(doc: Any, **kwargs: Any) -> str:
    """Strict JSON (RFC 8259): what has no value is null, never a bare NaN that parsers reject."""
    return json.dumps(_plain(doc), allow_nan=False, **kwargs)


def write_atomic(path: Path, data: bytes) -> None:
    """``path`` holds ``data`` or what it held before, never part of it: a run stopped while
    writing leaves no half file for the next reader."""
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_bytes(data)
    tmp.replace(path)
