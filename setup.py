"""Builds the compiled device loop (exo_hri_bench/csrc/); everything else is in pyproject.toml.

The extension is optional: without a C compiler the install still succeeds and the plant runs in
Python (the same numbers, slower; ``exo_hri_bench.native.available()`` says which).
"""

import sys

from setuptools import Extension, setup

# no fused multiply-add: the C loop must round exactly as its Python reference does
flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
sources = [f"exo_hri_bench/csrc/{name}.c" for name in ("plant", "icpg", "score", "estimator", "sensors")]
setup(ext_modules=[Extension("exo_hri_bench._native", sources,
                             depends=["exo_hri_bench/csrc/numpy_sum.h", "exo_hri_bench/csrc/limits.h"],
                             extra_compile_args=flags,
                             libraries=[] if sys.platform == "win32" else ["m"], optional=True)])
