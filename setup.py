"""Builds the compiled device loop (exo_hri_bench/csrc/) and discovers the packages; everything else is
in pyproject.toml.

The extension is required: it is the one implementation of the plant loop, the iCPG rollout, the
period's scoring, the sensor readings and the estimator's block (their Python statements are the
tests' oracles, tests/oracle/). Without a C compiler the install fails and says so.
"""

import sys

from setuptools import Extension, find_packages, setup

# no fused multiply-add: the C loop rounds exactly as its oracle (tests/oracle/) does, so they compare exactly
flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
sources = [f"exo_hri_bench/csrc/{name}.c" for name in ("plant", "icpg", "score", "estimator", "sensors", "reflect")]
# every folder with an __init__.py, found (a hand-kept list once left one out of the wheel), and the
# charter's top-level data folders as the packages the code loads them from (pyproject's package-dir)
packages = find_packages(include=("exo_hri_bench", "exo_hri_bench.*", "baselines", "baselines.*"))
packages += ["exo_hri_bench.assets", "exo_hri_bench.tasks"]
setup(packages=packages,
      ext_modules=[Extension("exo_hri_bench._native", sources,
                             depends=[f"exo_hri_bench/csrc/{h}.h" for h in ("numpy_sum", "limits", "reflect")],
                             extra_compile_args=flags,
                             libraries=[] if sys.platform == "win32" else ["m"])])
