"""Printing results: one JSON object for scripts (``--json``), or aligned lines for people."""

from __future__ import annotations

import json
import math
from typing import Any


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def emit(result: dict[str, Any], as_json: bool) -> None:
    """Print ``result`` as one JSON line, or as ``key: value`` lines."""
    if as_json:
        print(json.dumps(_clean(result)), flush=True)
        return
    width = max((len(k) for k in result), default=0)
    for key, value in result.items():
        if isinstance(value, float):
            value = f"{value:.4g}"
        print(f"{key:<{width}}  {value}")
