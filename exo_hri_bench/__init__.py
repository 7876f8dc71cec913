"""exo-hri-bench: a physics-rich benchmark for personalizing lower-limb exoskeleton gait.

Importing the package registers the Gymnasium ids (``ExoHRI/...``) and imports neither torch nor
stable-baselines3; the heavy pieces load when first used.
"""

from __future__ import annotations

import logging

__version__ = "0.20.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())


def _register() -> None:
    try:
        from exo_hri_bench.envs.registration import register_envs
    except ImportError:  # gymnasium missing: the pure-math modules still work
        return
    register_envs()


_register()
