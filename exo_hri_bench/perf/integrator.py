"""How far the 5 ms physics drifts from a finer-step reference, per integrator.

The benchmark runs its physics at the 200 Hz sensor rate. Whether that step is accurate enough is a
measured property, not an assumption: the same nominal-gait trial (iCPG at Ω driving the exo's PD
targets on the treadmill, random muscle excitations held for 100 ms, all from one seed) is run at
the benchmark step with each integrator and at a step ``refine`` times finer with implicitfast, and
the joint-angle and interaction-torque errors against that reference are reported.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import INTEGRATORS, SceneConfig
from exo_hri_bench.perf.nominal_gait import NominalGait

#: Muscle excitations are drawn uniformly in [0, MAX_EXCITATION] and held for HOLD_S.
MAX_EXCITATION = 0.3
HOLD_S = 0.1


def nominal_trial(cfg: SceneConfig, duration_s: float, control_dt: float, seed: int) -> dict:
    """Joint angles (exo then human, rad) and interaction torques (N·m) sampled every ``control_dt``;
    the physics steps ``control_dt / cfg.timestep`` times per sample."""
    substeps = round(control_dt / cfg.timestep)
    if substeps < 1 or abs(substeps * cfg.timestep - control_dt) > 1e-12:
        raise ValueError(f"control_dt {control_dt} must be a whole multiple of the timestep {cfg.timestep}")
    physics = make_physics(cfg)
    gait = NominalGait(physics, dt=control_dt)
    rng = np.random.default_rng(seed)
    n_muscles = len(physics.muscle_names)
    hold = round(HOLD_S / control_dt)
    n = round(duration_s / control_dt)
    angles, torques = np.empty((n, 10)), np.empty((n, 4))
    for k in range(n):
        physics.set_exo_targets(gait.next_targets())
        if k % hold == 0:
            excitation = rng.uniform(0.0, MAX_EXCITATION, n_muscles)
        physics.set_muscle_excitations(excitation)
        for _ in range(substeps):
            physics.step()
        angles[k, :4] = physics.exo_joint_angles()
        angles[k, 4:] = physics.human_joint_angles()
        torques[k] = physics.interaction_torques()
    warnings = int(sum(w.number for w in physics.data.warning))
    return {"angles": angles, "torques": torques, "warnings": warnings}


def integrator_accuracy(duration_s: float = 6.0, refine: int = 10, seed: int = 0,
                        integrators: tuple[str, ...] = INTEGRATORS) -> dict:
    """Errors of each integrator at the default step against an implicitfast run ``refine``× finer."""
    base = SceneConfig()
    dt = base.timestep
    ref = nominal_trial(dataclasses.replace(base, timestep=dt / refine, integrator="implicitfast"),
                        duration_s, dt, seed)
    tau_rms = float(np.sqrt(np.mean(ref["torques"] ** 2)))
    rows = {}
    for name in integrators:
        run = nominal_trial(dataclasses.replace(base, integrator=name), duration_s, dt, seed)
        dq = np.degrees(run["angles"] - ref["angles"])
        dtau = run["torques"] - ref["torques"]
        rows[name] = {
            "angle_rmse_deg": float(np.sqrt(np.mean(dq ** 2))),
            "angle_max_err_deg": float(np.abs(dq).max()),
            "torque_rmse_nm": float(np.sqrt(np.mean(dtau ** 2))),
            "torque_rmse_over_rms": float(np.sqrt(np.mean(dtau ** 2)) / tau_rms),
            "warnings": run["warnings"],
        }
    return {"timestep_s": dt, "reference_timestep_s": dt / refine, "duration_s": duration_s, "seed": seed,
            "reference_torque_rms_nm": tau_rms, "integrators": rows}
