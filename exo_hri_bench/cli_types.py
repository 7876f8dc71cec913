"""Parameter types the command lines share (click)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import click


class FiniteRange(click.FloatRange):
    """click's ``FloatRange`` that also refuses NaN (every comparison with NaN is false, so a plain
    range lets it through) and ±inf, naming the option."""

    name = "finite float range"

    def convert(self, value, param, ctx):
        x = super().convert(value, param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return x


def out_dir_param(ctx, param, value):
    """An output folder (a click callback): named, creatable and writable — probed by creating a file
    in it, since permission bits say nothing to root or about /proc — checked before any work starts
    (a usage error naming the option, not a traceback after a long run)."""
    if value is None:
        return None
    if not value.strip():
        raise click.BadParameter("must name a folder (got an empty string)")
    path = Path(value)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise click.BadParameter(f"cannot write into folder {value!r}: {exc.strerror or exc}") from None
    return str(path)


def seed_list_param(ctx, param, value):
    """``--seed-list a,b,…`` (a click callback): distinct training seeds, or None."""
    if value is None:
        return None
    from exo_hri_bench.validation import distinct_ints

    try:
        return distinct_ints(value, 0, 2**31 - 1, param.opts[0])
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


def training_seeds(count: int, offset: int, listed: list[int] | None) -> list[int]:
    """The training seeds a command runs: ``--seed-list`` when given, else ``count`` from ``offset``."""
    return list(listed) if listed else list(range(offset, offset + count))
