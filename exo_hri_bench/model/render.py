"""Render the model walking under the nominal gait: the iCPG at Ω drives the exo's PD targets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from exo_hri_bench.cpg import ICPG, ICPGParams
from exo_hri_bench.gait import NOMINAL_HIP_AMPLITUDE_DEG
from exo_hri_bench.model.scene import SceneConfig, make_physics

#: Exo joint sign between the gait fit (knee flexion negative, gait.py) and the model (flexion positive).
FIT_TO_MODEL_SIGN = np.array([1.0, 1.0, -1.0, -1.0])


def fourier_to_exo_targets(q_fit: np.ndarray) -> np.ndarray:
    """Gait-fit joint angles (order cpg.JOINTS) to exo PD targets in the model's convention."""
    return FIT_TO_MODEL_SIGN * q_fit


def walking_speed(leg_length_m: float, omega_rad_s: float, rho_deg: float = NOMINAL_HIP_AMPLITUDE_DEG) -> float:
    """Treadmill speed (m/s) matching a gait: two steps per cycle, each 2·L·sin(excursion / 2)."""
    step = 2.0 * leg_length_m * math.sin(math.radians(rho_deg) / 2.0)
    return 2.0 * step * omega_rad_s / (2.0 * math.pi)


def render_nominal_gait(out: str | Path, duration_s: float = 4.0, camera: str = "side", fps: int = 30,
                        cfg: SceneConfig | None = None, width: int = 480, height: int = 360) -> Path:
    """Simulate ``duration_s`` of nominal gait and write an MP4 (H.264 via imageio-ffmpeg)."""
    import imageio.v2 as imageio

    cfg = cfg or SceneConfig()
    physics = make_physics(cfg)
    cpg = ICPG(ICPGParams(dt=physics.model.opt.timestep))
    physics.set_belt_speed(walking_speed(cfg.user.hip_height_m, cpg.params.omega_ss))
    steps_per_frame = max(1, round(1.0 / (fps * physics.model.opt.timestep)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=8) as writer:
        for _ in range(round(duration_s * fps)):
            for _ in range(steps_per_frame):
                cpg.step(0.0)
                physics.set_exo_targets(fourier_to_exo_targets(cpg.joint_references()))
                physics.step()
            writer.append_data(physics.render(height=height, width=width, camera_id=camera))
    return out
