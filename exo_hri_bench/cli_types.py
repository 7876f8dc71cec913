"""Parameter types the command lines share (click)."""

from __future__ import annotations

import math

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
