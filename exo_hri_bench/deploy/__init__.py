"""From a trained policy toward a device: the pre-hardware validation (``exo-hri-bench validate``)."""

#: Check groups beyond the nominal episode's (parity, bounded commands, timing), which always run.
GROUPS = ("latency", "jitter", "loss", "split mode", "sensor noise", "motor torque gain", "servo gains",
          "held-out cohort", "fault drill")
#: Wall seconds one decision may take in ``validate`` before the run stops as a timing failure.
#: Generous (a device decides every 0.1 s; the timing check reports the real margin): validate runs
#: on shared hosts, and the deadline is there so that a policy far too slow fails in seconds, not hours.
DECISION_DEADLINE_S = 0.5
