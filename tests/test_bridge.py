"""The opensourceleg bridge: bridge files are checked field by field; OslExo drives the SDK's own
actuator classes in the SDK's offline mode (T-Motor, through python-can) and simulated actuators that
implement the SDK's ActuatorBase on the plant; mounting and unit conversions are live (a wrong
direction reads mirrored); a bad command moves nothing; a lab's SDK-style loop walks the simulated
wearer; and a session through the bridge equals the in-process one to the conversions' rounding."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("opensourceleg", reason="the README's set-up installs opensourceleg")

from opensourceleg.actuators.base import CONTROL_MODES, ActuatorBase  # noqa: E402
from opensourceleg.logging.exceptions import ControlModeException  # noqa: E402

from exo_hri_bench.device.protocol import DeviceError, ExoDevice  # noqa: E402
from exo_hri_bench.device.supervisor import SafetySupervisor, State  # noqa: E402
from exo_hri_bench.hardware.bridge_file import build_actuators, load_bridge, parse_bridge  # noqa: E402
from exo_hri_bench.hardware.osl_exo import OslExo, deadline_pace  # noqa: E402
from exo_hri_bench.hardware.sim_actuator import SimulatedActuator, SimulatedRig  # noqa: E402
from exo_hri_bench.joints import JOINTS  # noqa: E402
from exo_hri_bench.validation import ConfigError  # noqa: E402

EXAMPLE = "example"
TMOTOR = "opensourceleg.actuators.tmotor:TMotorServoActuator"


def _joint(i: int, **over) -> dict:
    table = {"class": TMOTOR, "gear_ratio": 9.0, "current_unit": "A", "direction": 1, "zero_rad": 0.0,
             "options": {"motor_type": "AK80-9", "motor_id": i + 1}}
    table.update(over)
    return table


def _file(**joint_over) -> dict:
    return {"rate_hz": 200, "joints": {j: _joint(i, **joint_over) for i, j in enumerate(JOINTS)}}


def test_the_example_bridge_file_loads_with_every_joint():
    spec = load_bridge(EXAMPLE)
    assert [j.joint for j in spec.joints] == list(JOINTS)
    assert spec.rate_hz == 200 and spec.joints[1].direction == -1 and spec.joints[2].zero_rad == 0.1


@pytest.mark.parametrize(("change", "named"), [
    (lambda d: d["joints"].pop("right_knee"), "missing ['right_knee']"),
    (lambda d: d["joints"].__setitem__("left_ankle", _joint(0)), "unknown ['left_ankle']"),
    (lambda d: d.__setitem__("rate", 200), "unknown keys ['rate']"),
    (lambda d: d.__setitem__("rate_hz", 0), "rate_hz must be positive"),
    (lambda d: d["joints"]["left_hip"].pop("gear_ratio"), "joints.left_hip.gear_ratio is missing"),
    (lambda d: d["joints"]["left_hip"].__setitem__("gear_ratio", -9), "gear_ratio must be positive"),
    (lambda d: d["joints"]["left_hip"].__setitem__("gear_ratio", math.nan), "gear_ratio must be a finite number"),
    (lambda d: d["joints"]["left_knee"].__setitem__("direction", 2), "left_knee.direction must be 1 or -1"),
    (lambda d: d["joints"]["left_knee"].__setitem__("direction", True), "left_knee.direction must be 1 or -1"),
    (lambda d: d["joints"]["left_hip"].__setitem__("current_unit", "amps"), "current_unit must be one of"),
    (lambda d: d["joints"]["left_hip"].__setitem__("zero_rad", 9.0), "zero_rad must lie within"),
    (lambda d: d["joints"]["left_hip"].__setitem__("class", "TMotorServoActuator"), "class must be 'module:Class'"),
    (lambda d: d["joints"]["left_hip"].__setitem__("position_gains", [1, 2]), "position_gains must be [kp"),
    (lambda d: d["joints"]["left_hip"]["options"].__setitem__("offline", True), "options may not set ['offline']"),
    (lambda d: d["joints"]["left_hip"].__setitem__("gain", 1), "unknown keys ['gain']"),
])
def test_a_wrong_field_is_named_with_its_joint(change, named):
    data = _file()
    change(data)
    with pytest.raises(ConfigError, match=named.replace("[", r"\[").replace("]", r"\]")):
        parse_bridge(data)


def test_a_file_that_is_not_a_bridge_file_is_refused_by_name(tmp_path):
    (tmp_path / "bad.toml").write_text("joints = [1, 2\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_bridge(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="cannot read"):
        load_bridge(tmp_path / "absent.toml")
    (tmp_path / "big.toml").write_bytes(b"#" * 70_000)
    with pytest.raises(ConfigError, match="not a bridge file"):
        load_bridge(tmp_path / "big.toml")


@pytest.mark.parametrize(("cls", "named"), [
    ("no_such_vendor.actuators:Drive", "cannot import no_such_vendor"),
    ("opensourceleg.actuators.tmotor:NoSuchActuator", "has no NoSuchActuator"),
    ("collections:OrderedDict", "is not an opensourceleg ActuatorBase"),
])
def test_an_actuator_class_that_cannot_be_built_is_named(cls, named):
    spec = parse_bridge(_file(**{"class": cls}))
    with pytest.raises(ConfigError, match=named):
        build_actuators(spec, offline=True)


def test_an_argument_the_class_does_not_take_is_named():
    data = _file()
    data["joints"]["left_hip"]["options"]["motor_type"] = "AK99-1"
    with pytest.raises(ConfigError, match="left_hip: .*refused its arguments"):
        build_actuators(parse_bridge(data), offline=True)


def test_oslexo_drives_the_sdks_tmotor_class_in_offline_mode():
    spec = load_bridge(EXAMPLE)
    actuators = build_actuators(spec, offline=True)
    from opensourceleg.actuators.tmotor import TMotorServoActuator

    assert all(isinstance(a, TMotorServoActuator) and a.is_offline for a in actuators.values())
    exo = OslExo(actuators, spec)
    assert isinstance(exo, ExoDevice)
    with pytest.raises(DeviceError, match="before start"):
        exo.write(np.zeros(4))
    with exo:
        assert all(a.mode is CONTROL_MODES.POSITION for a in actuators.values())
        t, values = exo.exchange(np.zeros((3, 4)))
        # offline readings are the SDK's defaults (0 rad, 0 A), through the bridge's mounting: q = d·(0 − zero)
        expected_q = [-j.direction * j.zero_rad for j in spec.joints]
        assert values.shape == (3, 8) and np.allclose(values[:, :4], expected_q) and np.all(values[:, 4:] == 0)
        assert np.all(np.diff(t) >= 0)


def test_from_file_builds_a_paced_exo_that_stops_its_actuators_however_the_block_ends():
    exo = OslExo.from_file(EXAMPLE, offline=True)
    assert exo.rate_hz == 200
    with pytest.raises(RuntimeError, match="the lab's code failed"), exo:
        exo.exchange(np.zeros((4, 4)))  # paced: 4 periods of 5 ms
        raise RuntimeError("the lab's code failed")
    assert not exo._started and exo.counts["periods"] == 5  # the posture at start, then 4


def test_the_simulated_actuator_is_a_complete_sdk_actuator():
    rig = SimulatedRig.for_task("weak_muscle", load_bridge(EXAMPLE))
    a = rig.actuators["left_knee"]
    assert isinstance(a, ActuatorBase) and not getattr(SimulatedActuator, "__abstractmethods__", None)
    assert a.MOTOR_CONSTANTS.NM_PER_AMP == pytest.approx(0.115)  # the T-Motor class's, read offline
    a.start()
    with pytest.raises(ControlModeException):  # the SDK's own mode gate: not in position mode yet
        a.set_output_position(0.1)
    a.set_control_mode(CONTROL_MODES.POSITION)
    with pytest.raises(ControlModeException):
        a.set_motor_current(100.0)
    with pytest.raises(ValueError, match="CURRENT mode is not simulated"):
        a.set_control_mode(CONTROL_MODES.CURRENT)
    with pytest.raises(ValueError, match="finite"):
        a.set_motor_position(math.nan)


def test_a_mounting_is_live_a_mirrored_direction_reads_mirrored():
    spec = load_bridge(EXAMPLE)
    rig = SimulatedRig.for_task("weak_muscle", spec)
    data = _file()
    for j in spec.joints:  # the same file but the left hip's direction flipped
        data["joints"][j.joint].update(direction=j.direction, zero_rad=j.zero_rad)
    data["joints"]["left_hip"]["direction"] = -spec.joints[0].direction
    for exo, mirrored in ((OslExo(rig.actuators, spec), 1.0), (OslExo(rig.actuators, parse_bridge(data)), -1.0)):
        exo.start()  # runs a period: the sample the actuators hold now is the sensor model's
        measured = rig.sample[1][:4]
        q = exo.read().q
        assert q[0] == pytest.approx(mirrored * measured[0], abs=1e-12)
        assert q[1:] == pytest.approx(measured[1:], abs=1e-12)


def _supervised():
    """The example bridge over a simulated rig, behind a supervisor armed at the posture it read."""
    from exo_hri_bench.simulator.endpoint import device_limits

    spec = load_bridge(EXAMPLE)
    rig = SimulatedRig.for_task("weak_muscle", spec)
    sup = SafetySupervisor(device_limits(rig.device), spec.dt)
    exo = OslExo(rig.actuators, spec, sup, clock=rig.sample_time)
    exo.start()
    return spec, rig, sup, exo


def test_with_a_supervisor_a_bad_command_moves_nothing_and_holds_the_posture():
    spec, rig, sup, exo = _supervised()
    assert sup.state is State.ACTIVE
    posture = exo.read().q.copy()
    exo.exchange(np.repeat(posture[None], 5, axis=0))
    exo.write(np.array([0.1, math.nan, 0.0, 0.0]))
    assert sup.state is State.FAULT and np.all(np.isfinite(rig.targets))
    held = rig.targets.copy()
    exo.exchange(np.repeat((posture + 0.3)[None], 5, axis=0))  # refused while latched
    assert np.array_equal(rig.targets, held)
    bare = OslExo(rig.actuators, spec)
    bare.start()
    with pytest.raises(DeviceError, match="nothing was commanded"):
        bare.write(np.array([0.0, 0.0, math.inf, 0.0]))
    assert np.array_equal(rig.targets, held) and bare.counts["refused"] == 1


def test_a_reading_that_is_not_finite_is_no_sample_and_the_watchdog_holds():
    spec, rig, sup, exo = _supervised()
    posture = exo.read().q.copy()
    exo.exchange(np.repeat(posture[None], 3, axis=0))
    good = exo.read()
    broken = rig.actuators["right_knee"]
    real_update = broken.update

    def bad_encoder():
        real_update()
        broken._position = math.nan

    broken.update = bad_encoder
    exo.exchange(np.repeat(posture[None], sup.limits.watchdog_periods + 1, axis=0))
    assert exo.read() is good and exo.counts["bad_readings"] == sup.limits.watchdog_periods + 1
    assert sup.state is State.HOLD and sup.fault_code == "watchdog_sample"


def test_a_labs_sdk_loop_walks_the_simulated_wearer():
    """An opensourceleg-style position controller: the SDK's own calls, nothing of this project's
    controller — a slow knee swing tracked by the simulated Indego's drive."""
    rig = SimulatedRig.for_task("weak_muscle", load_bridge(EXAMPLE), seed=3)
    acts = list(rig.actuators.values())
    for a in acts:
        a.start()
        a.set_control_mode(CONTROL_MODES.POSITION)
        a.set_position_gains(40.0, 0.0, 400.0, 0.0)
        a.update()
    start = [a.output_position for a in acts]
    measured, goals = [], []
    t0 = rig.sample_time()
    for k in range(400):  # 2 s at 200 Hz: the hips held, the knees swung ±0.15 rad at 0.5 Hz
        for a in acts:
            a.update()
        goal = [s + (0.15 * math.sin(2 * math.pi * 0.5 * k / 200) if i >= 2 else 0.0) for i, s in enumerate(start)]
        measured.append([a.output_position for a in acts])
        goals.append(goal)
        for a, g in zip(acts, goal, strict=True):
            a.set_output_position(g)
    measured, goals = np.array(measured), np.array(goals)
    assert rig.sample_time() - t0 == pytest.approx(400 / 200)  # one period per round of update()s
    assert acts[0].position_gains == (40.0, 0.0, 400.0, 0.0)
    for knee in (2, 3):  # the knees follow the swing, against the walking wearer
        assert np.corrcoef(measured[:, knee], goals[:, knee])[0, 1] > 0.7
    assert np.max(np.abs(measured - goals)) < 0.3  # within the supervisor's 0.5 rad tracking limit
    assert any(abs(a.motor_current) > 0.01 for a in acts)


def test_deadline_pace_waits_to_the_next_period_and_counts_late_ones():
    now = [0.0]
    slept = []
    pace = deadline_pace(0.005, clock=lambda: now[0], sleep=lambda s: (slept.append(s), now.__setitem__(0, now[0] + s)))
    pace()
    now[0] += 0.001
    pace()
    now[0] += 0.020  # overran
    pace()
    assert slept == pytest.approx([0.005, 0.004]) and pace.late == 1


@pytest.mark.slow
def test_a_session_through_the_bridge_is_the_in_process_one_to_rounding_and_repeats_bit_for_bit():
    from exo_hri_bench.deploy.validate import BRIDGE_TOLERANCE, load_policy, run_trial
    from exo_hri_bench.hardware.bridged import SimulatedBridge

    policy, _ = load_policy("acpg", "weak_muscle", 0, 0)
    bridge = SimulatedBridge(EXAMPLE)
    direct = run_trial(policy, "weak_muscle", 1, link="direct")
    bridged = run_trial(policy, "weak_muscle", 1, link="direct", bridge=bridge)
    again = run_trial(policy, "weak_muscle", 1, link="direct", bridge=bridge)
    worst = max(float(np.max(np.abs(direct["record"][k] - bridged["record"][k]))) for k in direct["record"]
                if len(direct["record"][k]))
    assert 0 < worst <= BRIDGE_TOLERANCE  # the conversions round (not zero), and no more than that
    assert np.array_equal(direct["actions"], bridged["actions"]) and direct["metrics"] == bridged["metrics"]
    assert all(np.array_equal(bridged["record"][k], again["record"][k]) for k in bridged["record"])
    assert sum(bridged["device"]["interventions"].values()) == 0


@pytest.mark.slow
def test_split_mode_through_the_bridge_walks_as_without_it():
    """The device-side 200 Hz loop driving the SDK objects: the same episode as the emulator's own to
    the conversions' rounding, every target through the supervisor, none clipped."""
    from exo_hri_bench.deploy.validate import load_policy, run_split_trial
    from exo_hri_bench.hardware.bridged import SimulatedBridge

    policy, _ = load_policy("acpg", "weak_muscle", 0, 0)
    plain = run_split_trial(policy, "weak_muscle", 2)
    bridged = run_split_trial(policy, "weak_muscle", 2, bridge=SimulatedBridge(EXAMPLE))
    assert bridged["steps"] == plain["steps"] and bridged["device"]["state"] == "active"
    assert bridged["return"] == pytest.approx(plain["return"], rel=1e-9, abs=1e-9)
    assert bridged["metrics"]["steady_iae"] == pytest.approx(plain["metrics"]["steady_iae"], rel=1e-9)
    assert sum(bridged["device"]["interventions"].values()) == 0 and bridged["monitor"]["over_limit"] == 0


@pytest.mark.slow
def test_validate_accepts_the_bridge_as_its_device(tmp_path):
    from exo_hri_bench.deploy.validate import validate

    report = validate("acpg", "weak_muscle", tmp_path, budget_steps=0, groups=("fault drill",), bridge=EXAMPLE)
    assert report["device"].startswith("the emulated Indego through the bridge example")
    rows = {r["group"]: r for r in report["checks"]}
    assert rows["bridge"]["outcome"] == "works" and report["passed"]
    assert sum(r["group"] == "fault drill" and r["outcome"] == "stopped safely" for r in report["checks"]) == 4
    assert "through the bridge" in (text := (tmp_path / "report.md").read_text()) and "TMotorServoActuator" in text
    with pytest.raises(ConfigError, match="cannot read"):
        validate("acpg", "weak_muscle", tmp_path, budget_steps=0, groups=(), bridge=tmp_path / "none.toml")
