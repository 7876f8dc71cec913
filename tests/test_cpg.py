"""iCPG dynamics (paper eq. 2 and 4)."""

import math

import numpy as np
import pytest

from exo_hri_bench.icpg.cpg import ICPG, JOINTS, ICPGParams, frequency_acceleration
from exo_hri_bench.icpg.gait import HIP, KNEE, NOMINAL_HIP_AMPLITUDE_DEG
from exo_hri_bench.validation import ConfigError


def test_steady_state_frequency_is_omega_plus_psi_e():
    p = ICPGParams()
    for e in (-40.0, 0.0, 25.0, 90.0):
        cpg = ICPG(p)
        cpg.advance(e, duration=8.0)
        assert cpg.state.omega == pytest.approx(p.omega_ss + p.psi_omega * e, abs=1e-6)
        assert cpg.state.rho == pytest.approx(p.amplitude_ss + p.psi_rho * e, abs=1e-6)


def test_frequency_response_is_critically_damped():
    """The paper's γ(γ/4(·) − ω̇) form is critical damping: a step never overshoots and follows
    1 − (1 + t/τ) e^{−t/τ} with τ = 2/γ."""
    p = ICPGParams()
    cpg = ICPG(p)
    e = 50.0
    target = p.steady_state_frequency(e)
    tau = 2.0 / p.gamma_omega
    trace = []
    for k in range(1, 2001):
        cpg.step(e)
        trace.append((k * p.dt, cpg.state.omega))
    t, w = np.array(trace).T
    frac = (w - p.omega_ss) / (target - p.omega_ss)
    assert frac.max() <= 1.0 + 1e-9  # no overshoot
    analytic = 1.0 - (1.0 + t / tau) * np.exp(-t / tau)
    assert np.max(np.abs(frac - analytic)) < 0.01  # first-order integrator at dt = 2 ms
    # An under-damped variant (stiffness γ²/2, ζ ≈ 0.71) overshoots: the test can tell the difference.
    g = p.gamma_omega
    under = lambda w_, wd_: g * (0.5 * g * (target - w_) - wd_)  # noqa: E731
    w_, wd_, peak = p.omega_ss, 0.0, 0.0
    for _ in range(4000):
        wd_ += p.dt * under(w_, wd_)
        w_ += p.dt * wd_
        peak = max(peak, w_)
    assert peak > target + 1e-4


@pytest.mark.parametrize("e_eff", [1e3, 1e6, 1e12, 1e300])
def test_barrier_keeps_frequency_below_max_for_huge_energy(e_eff):
    p = ICPGParams()
    cpg = ICPG(p)
    for _ in range(5000):
        cpg.step(e_eff)
        s = cpg.state
        assert math.isfinite(s.omega) and math.isfinite(s.omega_dot) and math.isfinite(s.rho)
        assert s.omega < p.omega_max and s.rho < p.rho_max
    assert np.all(np.isfinite(cpg.joint_references()))


def test_barrier_decelerates_above_threshold_only():
    p = ICPGParams()
    e = p.energy_for_frequency(p.omega_threshold + 0.2)  # would settle above the threshold
    below = frequency_acceleration(p.omega_threshold - 0.01, 0.0, e, p)
    above = frequency_acceleration(p.omega_threshold + 0.1, 0.0, e, p)
    drive_above = p.gamma_omega**2 / 4 * (p.steady_state_frequency(e) - (p.omega_threshold + 0.1))
    assert below == pytest.approx(p.gamma_omega**2 / 4 * (p.steady_state_frequency(e) - p.omega_threshold + 0.01))
    assert above < drive_above  # the log term subtracts
    cpg = ICPG(p)
    cpg.advance(e, 10.0)
    # With the barrier the state settles strictly between threshold and the unbarriered target.
    assert p.omega_threshold < cpg.state.omega < p.steady_state_frequency(e)


def test_coupled_phases_lock_at_their_offsets():
    p = ICPGParams()
    cpg = ICPG(p)
    rng = np.random.default_rng(3)
    state = cpg.initial_state()
    state.phase = rng.uniform(0, 2 * np.pi, len(JOINTS))
    cpg.reset(state=state)
    cpg.advance(0.0, 20.0)
    phi = cpg.state.phase
    off = np.asarray(p.phase_offsets)
    rel = np.angle(np.exp(1j * ((phi - phi[0]) - (off - off[0]))))
    assert np.max(np.abs(rel)) < 1e-6
    # With the paper's sign and a positive η the locked state is unstable: phases drift away.
    cpg_bad = ICPG(p.replace(coupling=2.0))
    s = cpg_bad.initial_state()
    s.phase = s.phase + np.array([0.0, 0.01, -0.01, 0.02])
    cpg_bad.reset(state=s)
    cpg_bad.advance(0.0, 20.0)
    rel_bad = np.angle(np.exp(1j * ((cpg_bad.state.phase - cpg_bad.state.phase[0]) - (off - off[0]))))
    assert np.max(np.abs(rel_bad)) > 0.1


def test_fourier_output_equals_reference_curve():
    cpg = ICPG()
    s = np.linspace(0, 1, 50, endpoint=False)
    for si in s:
        phase = 2 * np.pi * si + np.asarray(cpg.params.phase_offsets)
        q = cpg.joint_references(phase=phase, rho=NOMINAL_HIP_AMPLITUDE_DEG)
        assert q[0] == pytest.approx(HIP(2 * np.pi * si), abs=1e-12)
        assert q[2] == pytest.approx(KNEE(2 * np.pi * si), abs=1e-12)
        assert q[1] == pytest.approx(HIP(2 * np.pi * si + np.pi), abs=1e-12)
    # The Neo_Exos gait table (rounded to 0.1°; its knee entry at s = 0.7 is 0.08° off the fit itself).
    assert np.degrees(HIP(0.0)) == pytest.approx(26.9, abs=0.06)
    assert np.degrees(HIP(2 * np.pi * 0.5)) == pytest.approx(-8.1, abs=0.06)
    assert np.degrees(KNEE(2 * np.pi * 0.7)) == pytest.approx(-69.9, abs=0.15)
    assert np.degrees(KNEE(2 * np.pi * 0.1)) == pytest.approx(-17.5, abs=0.06)
    # Amplitude scales the oscillation about the offset ξ.
    q2 = cpg.joint_references(phase=np.zeros(4), rho=2 * NOMINAL_HIP_AMPLITUDE_DEG)
    assert q2[0] - HIP.a0 == pytest.approx(2 * (HIP(0.0) - HIP.a0))


def test_reference_velocity_matches_finite_difference():
    cpg = ICPG()
    cpg.advance(30.0, 0.5)
    q0, v0 = cpg.joint_references(), cpg.joint_reference_velocities()
    cpg.step(30.0)
    q1, v1 = cpg.joint_references(), cpg.joint_reference_velocities()
    fd = (q1 - q0) / cpg.params.dt
    assert np.allclose(0.5 * (v0 + v1), fd, atol=1e-3)  # trapezoid vs difference: second order
    assert np.max(np.abs(v0)) > 0.1


@pytest.mark.parametrize(
    ("field", "value"),
    [("gamma_omega", 0.0), ("gamma_rho", -1.0), ("omega_threshold", 3.5), ("rho_threshold", 1e3),
     ("dt", 0.0), ("psi_omega", float("nan")), ("omega_ss", 2.9)],
)
def test_invalid_params_raise_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        ICPGParams(**{field: value})


def test_nonfinite_energy_raises():
    with pytest.raises(ValueError, match="E_eff"):
        ICPG().step(float("nan"))


def test_gait_derivative_matches_finite_difference():
    phi = np.linspace(0, 2 * np.pi, 37)
    h = 1e-6
    for gait in (HIP, KNEE):
        fd = (gait(phi + h) - gait(phi - h)) / (2 * h)
        assert np.allclose(gait.derivative(phi), fd, atol=1e-7)


def test_the_c_rollout_follows_eq2_step_by_step():
    """csrc/icpg.c against the oracle built from eq. (2)'s per-term functions (tests/oracle/icpg.py),
    over energies that drive ω and ρ into the barriers, the guards and back, in blocks of 0 to 49
    steps, with the joint references of each block; and a C-rolled ICPG still pickles."""
    import pickle

    from oracle import icpg as oracle

    fast, ref = ICPG(ICPGParams(dt=0.005)), ICPG(ICPGParams(dt=0.005))
    rng = np.random.default_rng(0)
    seen_omega = []
    for _ in range(300):
        e, n = float(rng.choice([-400.0, 0.0, 400.0]) + rng.normal(0, 50)), int(rng.integers(0, 50))
        a, b = fast.rollout(e, n, references=True), oracle.rollout(ref, e, n)
        assert set(a) == set(b) == {"omega", "omega_ddot", "rho", "phase", "references"}
        for key in a:
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=oracle.TOLERANCE, err_msg=key)
        ref.state = fast.state.copy()  # each block from the same state: a bound per block, not a drift
        seen_omega.append(fast.state.omega)
    p = fast.params
    assert max(seen_omega) > p.omega_threshold and min(seen_omega) < 0.5  # the barrier and the floor were hit
    clone = pickle.loads(pickle.dumps(fast))
    np.testing.assert_array_equal(clone.rollout(10.0, 20)["phase"], fast.rollout(10.0, 20)["phase"])


def test_the_joint_references_equal_their_numpy_statement_bit_for_bit():
    """Eq. (4) in C (csrc/icpg.c) against its numpy statement (tests/oracle/icpg.py), exactly: any
    phase, one state or a block, a scalar ρ or one per row."""
    from oracle import icpg as oracle

    cpg = ICPG(ICPGParams())
    rng = np.random.default_rng(3)
    phase, rho = rng.uniform(-50, 50, size=(64, 4)), rng.uniform(0, 60, size=64)
    np.testing.assert_array_equal(cpg.joint_references(phase, rho), oracle.joint_references(cpg, phase, rho))
    np.testing.assert_array_equal(cpg.joint_references(phase[3], 37.5), oracle.joint_references(cpg, phase[3], 37.5))
    np.testing.assert_array_equal(cpg.joint_references(), oracle.joint_references(cpg, cpg.state.phase, cpg.state.rho))
