"""Named accessors over the composed model, so task code never indexes ``qpos`` by number.

``ExoHRIPhysics`` is a ``dm_control.mujoco.Physics``: it works with dm_control's ``named`` views,
rendering and ``control.Environment``. Array accessors return values in fixed, documented orders:
exo joints follow :data:`exo_hri_bench.joints.JOINTS` (left hip, right hip, left knee, right knee), the
human's follow :data:`HUMAN_JOINT_ORDER`, muscles follow :attr:`ExoHRIPhysics.muscle_names`.
Index arrays are computed once per model, so the accessors are cheap on the hot path.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

from exo_hri_bench.joints import JOINTS as EXO_JOINT_ORDER
from exo_hri_bench.model.human import HUMAN_JOINTS, SIDES
from exo_hri_bench.model.muscles import MUSCLE_NAMES
from exo_hri_bench.model.scene import BELT_CUFFS, FOOT_CUFFS, LIMB_CUFFS, SceneConfig, build_scene

HUMAN_JOINT_ORDER: tuple[str, ...] = tuple(f"{s}_{j}" for s in SIDES for j in HUMAN_JOINTS)
HUMAN_PREFIX, EXO_PREFIX = "human/", "indego/"
#: The human joints the exo spans and, for each, its exo joint: HUMAN_JOINT_ORDER[HUMAN_SPANNED[k]] is
#: driven by joints.JOINTS[EXO_OF_SPANNED[k]] (left hip, left knee, right hip, right knee).
HUMAN_SPANNED = np.array([0, 1, 3, 4])
EXO_OF_SPANNED = np.array([0, 2, 1, 3])


class _Indices:
    """Every index the accessors need, looked up by name once."""

    def __init__(self, m: mujoco.MjModel) -> None:
        def jid(name):
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise KeyError(f"joint {name!r} not in model")
            return i

        def aid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

        exo_j = [jid(EXO_PREFIX + n) for n in EXO_JOINT_ORDER]
        hum_j = [jid(HUMAN_PREFIX + n) for n in HUMAN_JOINT_ORDER]
        self.exo_qpos = np.array([m.jnt_qposadr[j] for j in exo_j])
        self.exo_dof = np.array([m.jnt_dofadr[j] for j in exo_j])
        self.human_qpos = np.array([m.jnt_qposadr[j] for j in hum_j])
        self.human_dof = np.array([m.jnt_dofadr[j] for j in hum_j])
        self.motors = np.array([aid(EXO_PREFIX + n) for n in EXO_JOINT_ORDER])
        self.muscle_names = tuple(f"{s}_{n}" for s in SIDES for n in MUSCLE_NAMES)
        self.muscles = np.array([aid(HUMAN_PREFIX + n) for n in self.muscle_names])
        self.muscle_act = np.array([m.actuator_actadr[a] for a in self.muscles])
        # (muscle, human joint) entries of the dense actuator-moment matrix, as flat indices
        self.moment_buffer = np.zeros((m.nu, m.nv))
        self.muscle_arm_flat = (self.muscles[:, None] * m.nv + self.human_dof[None, :])
        names = [n for n in LIMB_CUFFS + BELT_CUFFS + FOOT_CUFFS
                 if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"cuff_{n}") >= 0]
        self.cuff_names = tuple(names)
        self.cuffs = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"cuff_{n}") for n in names])
        self.cuff_sites = np.array([[m.wrap_objid[m.tendon_adr[t]], m.wrap_objid[m.tendon_adr[t] + 1]]
                                    for t in self.cuffs])
        self.cuff_stiffness = np.array(m.tendon_stiffness[self.cuffs])
        self.cuff_damping = np.array(m.tendon_damping[self.cuffs])
        # Where each (cuff, exo joint) entry of the sparse tendon Jacobian sits in data.ten_J (MuJoCo 4
        # keeps the sparsity structure in the model, so these addresses are fixed); -1 = structural 0.
        self.cuff_jac = None
        if hasattr(m, "ten_J_rownnz"):
            self.cuff_jac = np.full((len(self.cuffs), len(self.exo_dof)), -1)
            for c, t in enumerate(self.cuffs):
                adr, nnz = m.ten_J_rowadr[t], m.ten_J_rownnz[t]
                cols = list(m.ten_J_colind[adr:adr + nnz])
                for j, dof in enumerate(self.exo_dof):
                    if dof in cols:
                        self.cuff_jac[c, j] = adr + cols.index(dof)
        self.belt = aid("belt")
        self.pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HUMAN_PREFIX + "pelvis")
        self.root_qpos = {}
        for who, prefix in (("human", HUMAN_PREFIX), ("exo", EXO_PREFIX)):
            for ax in ("x", "z", "pitch"):
                j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}root_{ax}/")
                if j >= 0:
                    self.root_qpos[f"{who}_{ax}"] = m.jnt_qposadr[j]


class ExoHRIPhysics(dm_mujoco.Physics):
    """Physics of the human + Indego scene with named accessors (SI units, radians)."""

    scene_config = None

    def rebuild(self, cfg) -> None:
        """Recompile in place for another :class:`~exo_hri_bench.model.scene.SceneConfig` (e.g. the next
        cohort user's body); every cached index is looked up again."""
        root = build_scene(cfg)
        self.reload_from_xml_string(root.to_xml_string(), assets=root.get_assets())
        self.__dict__.pop("indices", None)
        self.scene_config = cfg

    @functools.cached_property
    def indices(self) -> _Indices:
        """Addresses (qpos, dof, actuator, activation, tendon) of every named quantity, looked up once:
        for code that must write state in bulk, e.g. setting a pose, without numbering it by hand."""
        return _Indices(self.model.ptr)

    # --------------------------------------------------------------------------------- joints
    def exo_joint_angles(self) -> np.ndarray:
        """Exo joint angles (rad), order left hip, right hip, left knee, right knee; flexion positive."""
        return self.data.qpos[self.indices.exo_qpos].copy()

    def exo_joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.indices.exo_dof].copy()

    def exo_joint_angle(self, side: str, joint: str) -> float:
        return float(self.data.qpos[self.indices.exo_qpos[EXO_JOINT_ORDER.index(f"{side}_{joint}")]])

    def human_joint_angles(self) -> np.ndarray:
        """Human joint angles (rad), order :data:`HUMAN_JOINT_ORDER`; flexion / dorsiflexion positive."""
        return self.data.qpos[self.indices.human_qpos].copy()

    def human_joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.indices.human_dof].copy()

    def human_joint_angle(self, side: str, joint: str) -> float:
        return float(self.data.qpos[self.indices.human_qpos[HUMAN_JOINT_ORDER.index(f"{side}_{joint}")]])

    @property
    def exo_dofs(self) -> np.ndarray:
        return self.indices.exo_dof.copy()

    @property
    def human_dofs(self) -> np.ndarray:
        return self.indices.human_dof.copy()

    def root_position(self, who: str = "human") -> dict[str, float]:
        """Sagittal root coordinates (x, z in m from standing, pitch in rad); empty when suspended."""
        out = {}
        for key, adr in self.indices.root_qpos.items():
            if key.startswith(who + "_"):
                out[key.split("_", 1)[1]] = float(self.data.qpos[adr])
        return out

    def pelvis_height(self) -> float:
        """Height of the human's mid-hip point above the floor (m)."""
        return float(self.data.xpos[self.indices.pelvis, 2])

    # ------------------------------------------------------------------------------ actuators
    def set_exo_targets(self, q: np.ndarray) -> None:
        """PD position targets of the four exo motors (rad), order :data:`EXO_JOINT_ORDER`."""
        self.data.ctrl[self.indices.motors] = q

    def motor_torques(self) -> np.ndarray:
        """Exo motor torques (N·m) after saturation at the motor limit, order :data:`EXO_JOINT_ORDER`."""
        return self.data.actuator_force[self.indices.motors].copy()

    @property
    def motor_torque_limits(self) -> np.ndarray:
        return self.model.actuator_forcerange[self.indices.motors, 1].copy()

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return self.indices.muscle_names

    def set_muscle_excitations(self, u: np.ndarray) -> None:
        """Neural excitations in [0, 1], order :attr:`muscle_names`."""
        self.data.ctrl[self.indices.muscles] = u

    def muscle_activations(self) -> np.ndarray:
        return self.data.act[self.indices.muscle_act].copy()

    def muscle_forces(self) -> np.ndarray:
        """Muscle forces (N, negative = pulling, MuJoCo's sign), order :attr:`muscle_names`."""
        return self.data.actuator_force[self.indices.muscles].copy()

    def muscle_lengths(self) -> np.ndarray:
        """Muscle–tendon unit lengths (m)."""
        return self.data.actuator_length[self.indices.muscles].copy()

    def muscle_moment_arms(self) -> np.ndarray:
        """Torque per unit pulling force, (n_muscles, human joints) in m: −∂L/∂q, so a positive
        value means the muscle flexes (dorsiflexes) that joint."""
        d = self.data.ptr
        idx = self.indices
        dense = idx.moment_buffer
        mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        return -dense.ravel()[idx.muscle_arm_flat]

    def set_belt_speed(self, speed_m_s: float) -> None:
        """Treadmill belt surface speed (m/s, positive carries the feet backward)."""
        if self.indices.belt >= 0:
            self.data.ctrl[self.indices.belt] = -speed_m_s

    # -------------------------------------------------------------------------------- cuffs
    @property
    def cuff_names(self) -> tuple[str, ...]:
        return self.indices.cuff_names

    def _cuff(self, name: str) -> int:
        try:
            return self.indices.cuff_names.index(name)
        except ValueError:
            raise KeyError(f"unknown cuff {name!r}; valid: {list(self.indices.cuff_names)}") from None

    def cuff_tension(self, name: str) -> float:
        """Scalar spring-damper force of a cuff (N), −k·d − c·ḋ; ≤ 0 while it stretches."""
        t = self.indices.cuffs[self._cuff(name)]
        m, d = self.model, self.data
        return float(-m.tendon_stiffness[t] * d.ten_length[t] - m.tendon_damping[t] * d.ten_velocity[t])

    def cuff_force(self, name: str) -> np.ndarray:
        """World-frame force (N) the cuff applies to the exo, pulling it toward the limb."""
        i = self._cuff(name)
        exo_site, human_site = self.indices.cuff_sites[i]
        delta = self.data.site_xpos[exo_site] - self.data.site_xpos[human_site]
        length = np.linalg.norm(delta)
        if length < 1e-12:
            return np.zeros(3)
        return self.cuff_tension(name) * delta / length

    def cuff_exo_torque(self, name: str) -> np.ndarray:
        """Generalized force (N·m) of one cuff on the four exo joints, order :data:`EXO_JOINT_ORDER`."""
        t = self.indices.cuffs[self._cuff(name)]
        return self._ten_jac(t)[self.indices.exo_dof] * self.cuff_tension(name)

    def interaction_torques(self) -> np.ndarray:
        """Ground-truth interaction torque on the exo joints (N·m): the sum over all cuffs."""
        idx = self.indices
        if idx.cuff_jac is None:
            return sum(self.cuff_exo_torque(n) for n in idx.cuff_names)
        d = self.data.ptr
        tension = -idx.cuff_stiffness * d.ten_length[idx.cuffs] - idx.cuff_damping * d.ten_velocity[idx.cuffs]
        return tension @ self.cuff_jacobian(d.ten_J)

    def cuff_jacobian(self, ten_j: np.ndarray) -> np.ndarray:
        """(cuffs, exo joints) block of ∂L/∂q from a copy of ``data.ten_J`` (MuJoCo ≥ 4 layout)."""
        jac = self.indices.cuff_jac
        return np.where(jac >= 0, np.asarray(ten_j)[..., jac], 0.0)

    def _ten_jac(self, t: int) -> np.ndarray:
        """Row ``t`` of the tendon Jacobian ∂L/∂q. MuJoCo 4 stores it sparse, its structure in the
        model (``ten_J_rowadr/rownnz/colind``); older versions store it dense in the data."""
        m, d = self.model.ptr, self.data.ptr
        row = np.zeros(m.nv)
        struct = m if hasattr(m, "ten_J_rownnz") else d
        if hasattr(struct, "ten_J_rownnz"):
            adr, nnz = struct.ten_J_rowadr[t], struct.ten_J_rownnz[t]
            row[struct.ten_J_colind[adr:adr + nnz]] = d.ten_J[adr:adr + nnz]
        else:
            row[:] = np.asarray(d.ten_J).reshape(m.ntendon, m.nv)[t]
        return row


def make_physics(cfg: SceneConfig | None = None, physics_class=None):
    """Compile the scene into an :class:`~exo_hri_bench.model.physics.ExoHRIPhysics` (or the subclass
    ``physics_class``)."""
    root = build_scene(cfg)
    physics = (physics_class or ExoHRIPhysics).from_xml_string(root.to_xml_string(), assets=root.get_assets())
    physics.scene_config = cfg or SceneConfig()
    return physics
