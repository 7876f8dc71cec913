"""The safety supervisor (issue 19): lifecycle, limits that always hold, the watchdog's HOLD and the
latches. Lockstep: one ``step`` per sensor period."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exo_hri_bench.device.supervisor import SafetyLimits, SafetySupervisor, State, gait_speed_limits
from exo_hri_bench.estimation.sensors import SensorConfig, SensorModel
from exo_hri_bench.icpg.cpg import ICPG, ICPGParams
from exo_hri_bench.icpg.targets import fourier_to_exo_targets
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.simulator.device import SimulatedExo

DT = 0.005


@pytest.fixture(scope="module")
def limits() -> SafetyLimits:
    physics = make_physics()
    exo = SimulatedExo(physics, SensorModel(SensorConfig.noise_free(), np.random.default_rng(0)))
    return SafetyLimits.from_servo_law(exo.servo_law, gait_speed_limits(ICPGParams()))


def _active(limits, q=None) -> SafetySupervisor:
    sup = SafetySupervisor(limits, DT)
    sup.configure()
    sup.activate(np.array([0.2, 0.2, 0.3, 0.3]) if q is None else q)
    return sup


def test_the_limits_come_from_the_drives_and_the_gait(limits):
    assert limits.torque_limit == (50.0, 50.0, 50.0, 50.0) and limits.gain == (300.0, 300.0, 300.0, 300.0)
    assert limits.damping == (10.0, 10.0, 10.0, 10.0)
    assert limits.position_low[2] == 0.0 and limits.position_high[0] == pytest.approx(1.9199)
    assert all(1.0 < v < 20.0 for v in limits.max_speed)  # rad/s: a gait's, not a step's


def test_the_nominal_gait_passes_untouched(limits):
    """What the controller commands on a normal gait is never clipped: the limits are not too tight."""
    cpg = ICPG(ICPGParams(dt=DT))
    q0 = fourier_to_exo_targets(cpg.joint_references())
    sup = _active(limits, q0)
    for k in range(800):  # 4 s, more than a gait cycle
        cpg.step(0.0)
        target = fourier_to_exo_targets(cpg.joint_references())
        out = sup.step(k * DT, None if k % 2 else target, None, target)
        np.testing.assert_array_equal(out, target)
    assert sum(sup.counts.values()) == 0 and sup.state is State.ACTIVE


def test_commands_are_refused_unless_active(limits):
    sup = SafetySupervisor(limits, DT)
    assert sup.step(0.0, None, None, np.zeros(4)) is None  # unconfigured: nothing commanded
    sup.configure()
    with pytest.raises(RuntimeError, match="only from unconfigured"):
        sup.configure()
    sup.step(0.0, None, None, np.ones(4))
    assert sup.counts["refused_inactive"] == 1 and sup.state is State.INACTIVE


def test_watchdog_holds_within_ten_periods_and_latches(limits):
    sup = _active(limits)
    q = np.array([0.2, 0.2, 0.3, 0.3])
    k_stop = 30
    for k in range(k_stop):
        sup.step(k * DT, q, np.zeros(4), q + 0.001)
    held_at = None
    for k in range(k_stop, k_stop + 40):
        out = sup.step(k * DT, q, np.zeros(4), None)
        if sup.state is State.HOLD and held_at is None:
            held_at = k
            np.testing.assert_array_equal(out, q)  # holds the posture where it is
    assert held_at is not None and abs(held_at - (k_stop + 10 - 1)) <= 1
    out = sup.step(1.0, q, np.zeros(4), q + 0.1)  # commands are ignored while latched
    assert sup.state is State.HOLD and np.array_equal(out, q) and sup.counts["refused_inactive"] == 1
    sup.clear_fault()
    assert sup.state is State.INACTIVE
    sup.activate(q)
    assert sup.state is State.ACTIVE and np.array_equal(sup.step(1.1, q, np.zeros(4), q + 0.001), q + 0.001)


def test_no_fresh_sample_also_trips_the_watchdog(limits):
    sup = _active(limits)
    for k in range(12):
        sup.step(k * DT, None, None, np.full(4, 0.25))
    assert sup.state is State.HOLD and sup.fault_code == "watchdog_sample"


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_command_is_a_fault_never_clamped(limits, bad):
    sup = _active(limits)
    q = np.array([0.2, 0.2, 0.3, 0.3])
    out = sup.step(0.0, q, np.zeros(4), np.array([0.2, bad, 0.3, 0.3]))
    assert sup.state is State.FAULT and sup.fault_code == "non_finite_command"
    np.testing.assert_array_equal(out, q)
    sup.clear_fault()
    with pytest.raises(ValueError):
        sup.activate(np.array([np.nan, 0, 0, 0]))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=4, max_size=4),
                min_size=1, max_size=60))
def test_any_command_stream_stays_inside_the_limits(limits, commands):
    sup = _active(limits)
    low, high = np.array(limits.position_low), np.array(limits.position_high)
    step_max = np.array(limits.max_speed) * DT
    last = np.array([0.2, 0.2, 0.3, 0.3])
    for k, c in enumerate(commands):
        out = sup.step(k * DT, last, np.zeros(4), np.array(c))
        assert np.all(np.isfinite(out)) and np.all(out >= low) and np.all(out <= high)
        assert np.all(np.abs(out - last) <= step_max + 1e-12) or sup.state in (State.FAULT, State.HOLD)
        # the drive's predicted PD demand (q = last, at rest) stays within the margin over the motor limit
        assert np.all(np.abs(np.array(limits.gain) * (out - last))
                      <= np.array(limits.torque_limit) * limits.torque_margin + 1e-9)
        if not np.all(np.isfinite(c)):
            assert sup.state is State.FAULT
            break
        last = out


def test_torque_limit_holds_a_far_target(limits):
    sup = _active(limits, np.array([0.2, 0.2, 0.3, 0.3]))
    q, v = np.array([0.2, 0.2, 0.3, 0.3]), np.array([-12.0, -12.0, -12.0, -12.0])
    # within the rate and tracking limits, but 0.4 rad ahead of a joint moving back at 12 rad/s:
    # 300 · 0.4 + 10 · 12 = 240 N·m asked, above 4 × 50 N·m
    sup._applied = q + 0.39  # a target already in force (as after a fast approach)
    out = sup.step(0.0, q, v, q + 0.4)
    tau = np.array(limits.gain) * (out - q) - np.array(limits.damping) * v
    assert np.all(np.abs(tau) <= np.array(limits.torque_limit) * limits.torque_margin + 1e-9)
    assert sup.counts["torque_clip"] == 1 and np.all(out < q + 0.4)
