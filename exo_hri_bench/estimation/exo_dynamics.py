"""The exoskeleton's rigid-body dynamics in Pinocchio, built from the simulator's own model source.

The exo-only tree comes from :func:`exo_hri_bench.model.exo.load_indego` — the same MJCF, fitted to
the same user, that the simulator attaches to the scene — written to a file and parsed by
``pinocchio.buildModelFromMJCF``, which reads only the first body under ``<worldbody>`` (so the
exo must be its own tree). In the treadmill mode the scene gives the exo's hip
module sagittal root joints (x, z, pitch); the same joints are added here, so the Pinocchio model
has the simulator's exo DOFs in the same order.

Pinocchio's ``rnea`` includes armature (read from the MJCF) but not joint damping; the damping of
each exo joint is read from the compiled MJCF and returned by :attr:`ExoDynamics.damping`.

Model mismatch emulates identification error: every exo link's mass is scaled by
``1 + mass_error_pct/100`` (inertia with it) and its centre-of-mass offset by
``1 + com_error_pct/100``.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import mujoco
import numpy as np

from exo_hri_bench.joints import JOINTS
from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.model.exo import load_indego
from exo_hri_bench.validation import ConfigError, require_finite

ROOT_JOINTS = ("root_x", "root_z", "root_pitch")


@dataclass(frozen=True)
class ModelMismatch:
    """Identification error of the estimator's exo model, in percent (0 = perfect model)."""

    mass_error_pct: float = 0.0
    com_error_pct: float = 0.0

    def __post_init__(self) -> None:
        for f in ("mass_error_pct", "com_error_pct"):
            if require_finite(self, f) <= -100.0:
                raise ConfigError(f"ModelMismatch.{f} must be > -100 (got {getattr(self, f)})")


def exo_mjcf(user: UserConfig, floating: bool, mismatch: ModelMismatch | None = None):
    """The exo-only MJCF (dm_control ``mjcf`` root) the estimator's model is built from."""
    exo = load_indego(user)
    mm = mismatch or ModelMismatch()
    for body in exo.find_all("body"):
        if body.inertial is None:
            continue
        ms = 1.0 + mm.mass_error_pct / 100.0
        body.inertial.mass = float(body.inertial.mass) * ms
        body.inertial.diaginertia = [float(x) * ms for x in body.inertial.diaginertia]
        body.inertial.pos = [float(x) * (1.0 + mm.com_error_pct / 100.0) for x in body.inertial.pos]
    if floating:
        hip = exo.find("body", "hip_module")
        for k, (name, jtype, axis) in enumerate(
            (("root_x", "slide", [1, 0, 0]), ("root_z", "slide", [0, 0, 1]), ("root_pitch", "hinge", [0, -1, 0]))
        ):
            hip.insert("joint", k, name=name, type=jtype, axis=axis)
    return exo


class ExoDynamics:
    """Pinocchio model of the Indego: ``M(q)``, ``C(q, q̇)q̇ + G(q)``, ``G(q)`` and inverse dynamics.

    Coordinates follow the simulator's exo DOFs: ``(root_x, root_z, root_pitch,)`` left hip, left
    knee, right hip, right knee. :attr:`joint_dofs` maps :data:`exo_hri_bench.joints.JOINTS` order onto
    them.
    """

    def __init__(self, user: UserConfig | None = None, floating: bool = True,
                 mismatch: ModelMismatch | None = None) -> None:
        import pinocchio as pin

        self._pin = pin
        self.user = user or UserConfig()
        self.floating = floating
        self.mismatch = mismatch or ModelMismatch()
        root = exo_mjcf(self.user, floating, self.mismatch)
        xml = root.to_xml_string()
        fd, path = tempfile.mkstemp(suffix=".xml", prefix="indego_")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(xml)
            self.model = pin.buildModelFromMJCF(path)
        finally:
            os.unlink(path)
        self.data = self.model.createData()
        mj = mujoco.MjModel.from_xml_string(xml)
        self.dof_names = tuple(mj.joint(i).name for i in range(mj.njnt))
        self.damping = np.array(mj.dof_damping)
        self.armature = np.array(mj.dof_armature)
        if not np.allclose(self.model.armature, self.armature):
            raise RuntimeError("Pinocchio did not read the MJCF armature; the estimator would be biased")
        self.joint_dofs = np.array([self.dof_names.index(j) for j in JOINTS])
        self.nv = self.model.nv

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Generalized force that produces ``a`` at (q, v): M(q)a + C(q, v)v + G(q) (N, N·m)."""
        return np.array(self._pin.rnea(self.model, self.data, q, v, a))

    def interaction_torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, motor_torque: np.ndarray) -> np.ndarray:
        """Eq. (1) solved for the human's torque on the exo joints (N·m, order joints.JOINTS):
        [M a + C v + G]_joints + b·q̇ − τ_motor, for a full state (q, v, a) of this model."""
        jd = self.joint_dofs
        return self.rnea(q, v, a)[jd] + self.damping[jd] * v[jd] - motor_torque

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = np.array(self._pin.crba(self.model, self.data, q))
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v)v + G(q)."""
        return np.array(self._pin.nonLinearEffects(self.model, self.data, q, v))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return np.array(self._pin.computeGeneralizedGravity(self.model, self.data, q))
