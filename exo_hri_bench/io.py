"""Files: results written atomically (a crash never leaves a half-written file) and JSON-safe; data
files (tasks, scenarios, cells) read with bounded size and depth."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from exo_hri_bench.validation import ConfigError

#: Largest JSON text read as configuration (characters) and deepest nesting: a task file is a few kB
#: and four levels deep; these bounds keep a hostile file from exhausting memory or the stack.
MAX_JSON_CHARS = 10_000_000
MAX_JSON_DEPTH = 32


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _depth(x: Any, limit: int) -> int:
    """Nesting depth of parsed JSON, iteratively (so a deep document cannot overflow the stack)."""
    deepest, stack = 0, [(x, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, dict | list):
            deepest = max(deepest, d)
            if deepest > limit:
                return deepest
            stack.extend((v, d + 1) for v in (node.values() if isinstance(node, dict) else node))
    return deepest


def load_json(text: Any, source: str) -> Any:
    """Parse configuration JSON; any defect (not text, too large, not JSON, NaN/Infinity, too deep) is a
    :class:`ConfigError` naming ``source``."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{source}: not UTF-8 text ({exc})") from exc
    if not isinstance(text, str):
        raise ConfigError(f"{source}: expected JSON text (got {type(text).__name__})")
    if len(text) > MAX_JSON_CHARS:
        raise ConfigError(f"{source}: {len(text)} characters, more than the {MAX_JSON_CHARS} a data file may have")
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except RecursionError as exc:
        raise ConfigError(f"{source}: nested deeper than {MAX_JSON_DEPTH} levels") from exc
    except ValueError as exc:  # JSONDecodeError, and the NaN/Infinity refusal
        raise ConfigError(f"{source}: not valid JSON ({exc})") from exc
    if _depth(data, MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise ConfigError(f"{source}: nested deeper than {MAX_JSON_DEPTH} levels")
    return data


def atomic_write(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars and arrays turned into plain Python (tuples into lists)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x
