"""Joint strength measured on the simulator: peak isometric torque of one leg's muscles per direction."""

from __future__ import annotations

import numpy as np

#: (joint, direction sign of the moment arm) per reported direction; + is flexion / dorsiflexion.
TORQUE_DIRECTIONS: dict[str, tuple[str, int]] = {
    "hip_flexion": ("hip", 1),
    "hip_extension": ("hip", -1),
    "knee_flexion": ("knee", 1),
    "knee_extension": ("knee", -1),
    "ankle_dorsiflexion": ("ankle", 1),
    "ankle_plantarflexion": ("ankle", -1),
}


def max_isometric_torques(physics, side: str = "left", pose: dict[str, float] | None = None,
                          active_only: bool = False) -> dict[str, float]:
    """Peak torque (N·m, positive) that one leg's fully activated muscles produce at each joint and
    direction, at rest in ``pose`` (human joint angles in rad; default all zero, the neutral pose).

    Every muscle whose moment arm at the joint has the direction's sign is activated (act = 1) at zero
    velocity; the torque is Σ moment arm × pulling force over those muscles. With ``active_only`` the
    passive part (the force at zero activation) is subtracted. The physics state is restored.
    """
    from exo_hri_bench.model.physics import HUMAN_JOINT_ORDER

    saved = physics.get_state().copy()
    act_saved = physics.data.act.copy()
    try:
        qpos = physics.data.qpos
        for k, name in enumerate(HUMAN_JOINT_ORDER):
            qpos[physics.indices.human_qpos[k]] = (pose or {}).get(name.split("_", 1)[1], 0.0)
        physics.data.qvel[:] = 0.0
        physics.forward()
        arms = physics.muscle_moment_arms()
        prefix = f"{side}_"
        leg = np.array([n.startswith(prefix) for n in physics.muscle_names])
        out = {}
        for direction, (joint, sign) in TORQUE_DIRECTIONS.items():
            col = HUMAN_JOINT_ORDER.index(prefix + joint)
            chosen = leg & (sign * arms[:, col] > 1e-6)
            total = 0.0
            for level in ((1.0, 0.0) if active_only else (1.0,)):
                physics.data.act[physics.indices.muscle_act] = np.where(chosen, level, 0.0)
                physics.forward()
                pull = -physics.muscle_forces()
                torque = float(np.sum(sign * arms[chosen, col] * pull[chosen]))
                total = torque if level == 1.0 else total - torque
            out[direction] = total
        return out
    finally:
        physics.set_state(saved)
        physics.data.act[:] = act_saved
        physics.forward()
