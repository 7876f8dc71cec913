"""The probes behind ``exo-hri-bench bench`` and ``model``: speed, integrator and estimator accuracy,
the nominal gait driver, task diagnostics, hostile-input fuzzing.
"""
