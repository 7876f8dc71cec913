"""Builds the compiled device loop (exo_hri_bench/csrc/); everything else is in pyproject.toml.

The extension is required: it is the one implementation of the plant loop, the iCPG rollout, the
period's scoring, the sensor readings and the estimator's block (their Python statements are the
tests' oracles, tests/oracle/). Without a C compiler the install fails and says so.
"""

import sys

from setuptools import Extension, setup

# no fused multiply-add: the C loop rounds exactly as its oracle (tests/oracle/) does, so they compare exactly
flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
sources = [f"exo_hri_bench/csrc/{name}.c" for name in ("plant", "icpg", "score", "estimator", "sensors")]
setup(ext_modules=[Extension("exo_hri_bench._native", sources,
                             depends=["exo_hri_bench/csrc/numpy_sum.h", "exo_hri_bench/csrc/limits.h"],
                             extra_compile_args=flags,
                             libraries=[] if sys.platform == "win32" else ["m"])])
