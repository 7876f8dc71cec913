"""From a trained policy toward a device: the pre-hardware validation (``exo-hri-bench validate``)."""

#: Check groups beyond the nominal episode's (parity, bounded commands, timing), which always run.
GROUPS = ("latency", "jitter", "loss", "sensor noise", "motor torque gain", "servo gains", "held-out cohort",
          "fault drill")
