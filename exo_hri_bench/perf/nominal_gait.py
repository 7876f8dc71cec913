"""Render the model walking under the nominal gait: the iCPG at Ω drives the exo's PD targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exo_hri_bench.icpg.cpg import ICPG, ICPGParams
from exo_hri_bench.icpg.targets import fourier_to_exo_targets, walking_speed
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig


class NominalGait:
    """The nominal gait as exo PD targets: the iCPG at Ω (E_eff = 0) stepped at ``dt`` (the physics
    step by default), with the treadmill set to the matching speed. One shared driver for the
    trials that walk the exo without an agent (render, integrator accuracy, walking timing,
    estimator trials)."""

    def __init__(self, physics, dt: float | None = None) -> None:
        self.cpg = ICPG(ICPGParams(dt=float(physics.model.opt.timestep) if dt is None else dt))
        physics.set_belt_speed(walking_speed(physics.scene_config.user.hip_height_m, self.cpg.params.omega_ss))

    def next_targets(self) -> np.ndarray:
        """Advance the iCPG one step; the four joint targets in the model's convention (rad)."""
        self.cpg.step(0.0)
        return fourier_to_exo_targets(self.cpg.joint_references())


def render_nominal_gait(out: str | Path, duration_s: float = 4.0, camera: str = "side", fps: int = 30,
                        cfg: SceneConfig | None = None, width: int = 480, height: int = 360) -> Path:
    """Simulate ``duration_s`` of nominal gait and write an MP4 (H.264 via imageio-ffmpeg)."""
    import imageio.v2 as imageio

    physics = make_physics(cfg or SceneConfig())
    gait = NominalGait(physics)
    steps_per_frame = max(1, round(1.0 / (fps * physics.model.opt.timestep)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=8) as writer:
        for _ in range(round(duration_s * fps)):
            for _ in range(steps_per_frame):
                physics.set_exo_targets(gait.next_targets())
                physics.step()
            writer.append_data(physics.render(height=height, width=width, camera_id=camera))
    return out
