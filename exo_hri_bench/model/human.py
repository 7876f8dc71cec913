"""The human lower body: pelvis and, per side, thigh, shank and foot, driven by 9 muscles per leg.

Built with ``dm_control.mjcf`` from a :class:`UserConfig` (no XML templating). Frames: x forward,
z up, hinges about y; hip flexion, knee flexion and ankle dorsiflexion are positive. Contacts: two
spheres per foot (heel, toe) on primitive geoms only. Muscles are ``general`` actuators of muscle
type with explicit forces, so strength scales them (MuJoCo's automatic ``force = -1`` would ignore a
strength factor, Geyer & Herr 2010). The strength factor scales the *active* force (gainprm[2]) only;
passive tissue force (biasprm[2]) stays at the healthy F_max — weakness here is neural, not a
change of tissue.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf

from exo_hri_bench.model.anthropometry import HEEL_FRACTION, UserConfig
from exo_hri_bench.model.muscles import (
    MUSCLE_FPMAX,
    MUSCLE_FVMAX,
    MUSCLE_LMAX,
    MUSCLE_LMIN,
    MUSCLE_RANGE,
    MUSCLE_TIMECONST,
    MUSCLE_VMAX,
    MUSCLES,
    REFERENCE_STATURE_M,
)
from exo_hri_bench.model.pulleys import place_pulley

SIDES: tuple[str, ...] = ("left", "right")
HUMAN_JOINTS: tuple[str, ...] = ("hip", "knee", "ankle")


@dataclass(frozen=True)
class JointProperties:
    """Range (rad) and passive properties of a human joint (assumptions). Ranges cover walking with a
    wide margin (gait uses about −10..30° hip, 0..70° knee, −20..15° ankle: the Neo_Exos controller's gait table). Every
    muscle's pulley is placed over the whole range (pulleys.py), so its moment arm keeps its sign there."""

    range: tuple[float, float]
    axis: tuple[float, float, float]
    stiffness: float  # N·m/rad about 0
    damping: float  # N·m·s/rad
    armature: float = 0.01  # kg·m², numerical regularization of the light distal segments


JOINT_PROPERTIES = {
    "hip": JointProperties((np.radians(-30.0), np.radians(90.0)), (0, -1, 0), 2.0, 2.0),
    "knee": JointProperties((0.0, np.radians(120.0)), (0, 1, 0), 2.0, 1.0),
    "ankle": JointProperties((np.radians(-50.0), np.radians(30.0)), (0, -1, 0), 5.0, 0.5),
}
#: Which joint's axis lies at the distal end of each segment, and the segment's child.
_PARENT_OF_JOINT = {"hip": "pelvis", "knee": "thigh", "ankle": "shank"}
_CHILD_OF_JOINT = {"hip": "thigh", "knee": "shank", "ankle": "foot"}
FOOT_SPHERE_RADIUS_M = 0.02
#: Height of the HAT (head-arms-trunk) centre of mass above the hip centre (fraction of stature).
HAT_COM_RATIO = 0.12


def _site_pos(user: UserConfig, segment: str, x: float, z: float) -> list[float]:
    if segment == "pelvis":
        return [x, 0.0, z]
    if segment == "foot":
        return [x * user.segment("foot").length, 0.0, z * user.ankle_height_m]
    return [x, 0.0, z * user.segment(segment).length]


def _joint_pos(user: UserConfig, joint: str) -> list[float]:
    """Position of ``joint`` in its parent segment's frame (the pelvis frame is at the mid-hip)."""
    if joint == "hip":
        return [0.0, 0.0, 0.0]
    parent = _PARENT_OF_JOINT[joint]
    return [0.0, 0.0, -user.segment(parent).length]


def build_human(user: UserConfig) -> mjcf.RootElement:
    """The human as an ``mjcf`` model rooted at the pelvis (attach it to a world)."""
    root = mjcf.RootElement(model="human")
    root.compiler.angle = "radian"
    root.compiler.autolimits = True
    d = root.default
    d.geom.contype = 0
    d.geom.conaffinity = 0
    d.geom.group = 2
    d.geom.rgba = [0.85, 0.7, 0.6, 1.0]
    d.site.group = 4
    d.site.size = [0.008]
    d.tendon.width = 0.004
    d.tendon.rgba = [0.7, 0.1, 0.1, 1.0]

    scale = user.height_m / REFERENCE_STATURE_M
    H = user.height_m
    pelvis = root.worldbody.add("body", name="pelvis")
    hat_mass = user.pelvis_mass_kg
    hat_com = HAT_COM_RATIO * H
    # HAT as a 0.6 H × 0.3 m × 0.2 m block for its inertia (assumption; it rides the harness).
    pelvis.add("inertial", pos=[0, 0, hat_com], mass=hat_mass,
               diaginertia=[hat_mass * ((0.3 * H) ** 2 + 0.1**2) / 3, hat_mass * ((0.3 * H) ** 2 + 0.15**2) / 3,
                            hat_mass * (0.15**2 + 0.1**2) / 3])
    pelvis.add("geom", name="pelvis", type="box", pos=[0, 0, 0.06], size=[0.09, user.hip_half_width_m + 0.04, 0.07])
    pelvis.add("geom", name="trunk", type="capsule", fromto=[0, 0, 0.15, 0, 0, 0.3 * H], size=[0.12])
    pelvis.add("site", name="belt_upper", pos=[0, 0, 0.12])
    pelvis.add("site", name="belt_lower", pos=[0, 0, -0.04])

    for side, sign in (("left", 1.0), ("right", -1.0)):
        y = sign * user.hip_half_width_m
        bodies = {"pelvis": pelvis}
        parent = pelvis
        for seg_name, joint in (("thigh", "hip"), ("shank", "knee"), ("foot", "ankle")):
            seg = user.segment(seg_name)
            jp = JOINT_PROPERTIES[joint]
            pos = _joint_pos(user, joint)
            if joint == "hip":
                pos = [0.0, y, 0.0]
            body = parent.add("body", name=f"{side}_{seg_name}", pos=pos)
            body.add("joint", name=f"{side}_{joint}", type="hinge", axis=list(jp.axis), range=list(jp.range),
                     stiffness=jp.stiffness, damping=jp.damping, armature=jp.armature)
            if seg_name == "foot":
                lf, h = seg.length, user.ankle_height_m
                heel_x, toe_x = -HEEL_FRACTION * lf, (1.0 - HEEL_FRACTION) * lf
                com_x = heel_x + seg.com
                body.add("inertial", pos=[com_x, 0, -0.5 * h], mass=seg.mass,
                         diaginertia=[seg.inertia_longitudinal, seg.inertia_sagittal, seg.inertia_transverse])
                r = FOOT_SPHERE_RADIUS_M
                body.add("geom", name=f"{side}_foot", type="box", pos=[0.5 * (heel_x + toe_x), 0, -0.5 * h],
                         size=[0.5 * lf, 0.045, 0.5 * h])
                body.add("site", name=f"{side}_foot_cuff", pos=[0.3 * lf, 0, -0.5 * h])
                for tag, x in (("heel", heel_x + r), ("toe", toe_x - r)):
                    body.add("geom", name=f"{side}_{tag}", type="sphere", pos=[x, 0, -h + r], size=[r],
                             contype=1, conaffinity=1, condim=3, friction=[1.0, 0.005, 0.0001], group=3)
            else:
                body.add("inertial", pos=[0, 0, -seg.com], mass=seg.mass,
                         diaginertia=[seg.inertia_transverse, seg.inertia_sagittal, seg.inertia_longitudinal])
                radius = (0.065 if seg_name == "thigh" else 0.045) * scale
                body.add("geom", name=f"{side}_{seg_name}", type="capsule",
                         fromto=[0, 0, 0, 0, 0, -seg.length], size=[radius])
                body.add("site", name=f"{side}_{seg_name}_cuff",
                         pos=[0, 0, -(0.5 if seg_name == "thigh" else 0.4) * seg.length])
            bodies[seg_name] = body
            parent = body
        _add_muscles(root, user, side, y, bodies, scale)
    _set_length_ranges(root)
    return root


def _joint_centre(user: UserConfig, joint: str, body: str) -> np.ndarray:
    """``joint``'s centre (x, z) in the frame of ``body``, one of the two segments it joins (the
    child's frame sits at the joint; y plays no part in the sagittal geometry)."""
    if body == _PARENT_OF_JOINT[joint]:
        x, _, z = _joint_pos(user, joint)
        return np.array([x, z])
    return np.zeros(2)


def _add_muscles(root, user, side, y, bodies, scale) -> None:
    """Each muscle's path: origin, one pulley site per joint crossed (pulleys.py), a via site mid-way
    along the segment between two crossings, insertion. A crossing's pulley goes on the joint's
    segment whose neighbouring path point is nearer the joint, so the straight segment across the
    joint reaches from the pulley to the farther point. A path end on the pulley's own segment is left
    out: that stretch has a constant length, which only shifts the tendon slack length MuJoCo derives
    from the length range (so the muscle's dynamics are the same), and its two sites would cost
    kinematics and tendon work every step."""
    for spec in MUSCLES:
        tendon = root.tendon.add("spatial", name=f"{side}_{spec.name}")
        seg, x, z = spec.origin
        points = [(seg, _site_pos(user, seg, x, z), "origin")]
        for crossing in spec.crossings[:-1]:
            via_seg = _CHILD_OF_JOINT[crossing.joint]
            points.append((via_seg, _site_pos(user, via_seg, 0.01 * crossing.side, -0.5), "via"))
        seg, x, z = spec.insertion
        points.append((seg, _site_pos(user, seg, x, z), "insertion"))
        path = [points[0]]
        # points[i] lies on the parent segment of crossing i's joint, points[i + 1] on its child
        for crossing, before, after in zip(spec.crossings, points[:-1], points[1:], strict=True):
            joint = crossing.joint
            parent, child = _PARENT_OF_JOINT[joint], _CHILD_OF_JOINT[joint]
            proximal = np.take(before[1], [0, 2]) - _joint_centre(user, joint, parent)
            distal = np.take(after[1], [0, 2])
            axis_y = JOINT_PROPERTIES[joint].axis[1]
            # The child turns relative to the parent by R_y(axis_y · q), the parent relative to the
            # child by its inverse.
            if np.linalg.norm(distal) >= np.linalg.norm(proximal):
                body, far, turn = parent, distal, axis_y
            else:
                body, far, turn = child, proximal, -axis_y
            # flexion (dorsiflexion) is positive: anterior paths flex the hip and ankle, posterior the knee
            flexes = crossing.side * (-1 if joint == "knee" else 1) > 0
            pulley = place_pulley(far, turn, JOINT_PROPERTIES[joint].range, crossing.moment_arm * scale, flexes)
            x, z = np.asarray(pulley.position) + _joint_centre(user, joint, body)
            if body == before[0] and path[-1] is before:
                path.pop()  # the pulley's own segment: a constant stretch (see the docstring)
            path.append((body, [float(x), 0.0, float(z)], f"{joint}_pulley"))
            path.append(after)
        if path[-2][0] == path[-1][0]:
            path.pop()  # the insertion on the last pulley's segment, likewise
        for body, pos, role in path:
            pos = [pos[0], y, pos[2]] if body == "pelvis" else pos  # the pelvis frame is at the mid-hip
            tendon.add("site", site=bodies[body].add("site", name=f"{side}_{spec.name}_{role}", pos=pos))
        f_active = spec.f_max * user.muscle_strength(spec.group)
        shape = [MUSCLE_LMIN, MUSCLE_LMAX, MUSCLE_VMAX, MUSCLE_FPMAX, MUSCLE_FVMAX]
        root.actuator.add(
            "general", name=f"{side}_{spec.name}", tendon=tendon, dyntype="muscle", gaintype="muscle",
            biastype="muscle", dynprm=list(MUSCLE_TIMECONST), ctrlrange=[0, 1], ctrllimited=True,
            gainprm=[*MUSCLE_RANGE, f_active, 200.0, *shape],
            biasprm=[*MUSCLE_RANGE, spec.f_max, 200.0, *shape],
        )


def _set_length_ranges(root: mjcf.RootElement, samples: int = 13) -> None:
    """Each muscle's MTU length range over the ranges of the joints it crosses, by sampling a grid.

    Done here on the human alone (pelvis fixed), since MuJoCo's own simulation-based computation at
    compile time would run on the full scene, where cuffs and the exo restrict the joints.
    """
    root.compiler.lengthrange.mode = "none"
    physics = mjcf.Physics.from_mjcf_model(root)
    root.compiler.lengthrange.mode = "muscle"  # the explicit ranges below are used (useexisting)
    m, d = physics.model.ptr, physics.data.ptr
    for spec, side in itertools.product(MUSCLES, SIDES):
        joints = [f"{side}_{c.joint}" for c in spec.crossings]
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
        tid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"{side}_{spec.name}")
        grids = [np.linspace(*m.jnt_range[j], samples) for j in jids]
        lengths = []
        for values in itertools.product(*grids):
            d.qpos[:] = 0.0
            for j, v in zip(jids, values, strict=True):
                d.qpos[m.jnt_qposadr[j]] = v
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_tendon(m, d)
            lengths.append(d.ten_length[tid])
        root.find("actuator", f"{side}_{spec.name}").lengthrange = [float(min(lengths)), float(max(lengths))]

