"""From a trained policy toward a device: the pre-hardware validation (``exo-hri-bench validate``)."""
