"""Intelligent central pattern generator (iCPG): equations (2) and (4) of the iCPG paper.

Frequency ω(t) and amplitude ρ(t) are critically damped second-order systems driven by the effective
interaction energy E_eff, with a step-activated logarithmic deceleration ("barrier") above the
thresholds ω_th+, ρ_th+ (paper eq. 2)::

    ω̈ = γ_ω (γ_ω/4 (Ω + ψ_ω E_eff − ω) − ω̇) + k_ω u(ω − ω_th) log((ω_max − ω)/(ω_max − ω_th))
    ρ̈ = γ_ρ (γ_ρ/4 (A_ρ + ψ_ρ E_eff − ρ) − ρ̇) + k_ρ u(ρ − ρ_th) log((ρ_max − ρ)/(ρ_max − ρ_th))
    φ̇_i = ω + Σ_j η_ij sin(φ_i − φ_j − φ_ij)

and the joint references are the Fourier series of eq. (4), ``q_i = ξ_i + ρ Σ_k a_ik cos kφ_i + b_ik
sin kφ_i``, with the normal-gait fit of ``gait.py``.

Integrator: semi-implicit (symplectic) Euler at a fixed step ``dt`` — velocities are advanced with the
acceleration of the current state, then positions with the new velocities. For the critically damped
dynamics with γ·dt ≪ 1 it is stable and first-order accurate; 2 ms is the default.

Two guards sit *outside* equation (2) and never act for ordinary inputs:

* the log argument is floored at ``LOG_ARG_FLOOR`` so the barrier saturates at a large finite
  deceleration instead of producing NaN once a discrete step lands at or beyond the maximum;
* after each step ω and ρ are projected to at most ``max − margin`` (and at least 0, since a gait
  cannot run backwards), killing the velocity that pushed them there. The log barrier alone
  cannot stop an arbitrarily large E_eff in a fixed-step integrator; the projection guarantees
  ω < ω_max and ρ < ρ_max for every input, as a real device's software limits would.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field

import numpy as np

from exo_hri_bench import native
from exo_hri_bench.icpg.gait import HIP, KNEE, NOMINAL_HIP_AMPLITUDE_DEG, FourierGait
from exo_hri_bench.joints import JOINTS
from exo_hri_bench.validation import ConfigError, bounded, check_bounds, is_real, replace_checked, require_less

#: Exo joints driven by the iCPG, in the order used by every array in this module.
#: Adjacent joints that are phase-coupled: the two hips, and each hip with its knee.
COUPLED_PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (0, 2), (1, 3))

LOG_ARG_FLOOR = 1e-9
_TWO_PI = 2.0 * math.pi


_DP, _IP = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)


#: ``IcpgBlock`` of csrc/icpg.c, built from the table C states (csrc/reflect.h).
_IcpgBlock = native.structure("icpg")


@dataclass(frozen=True)
class ICPGParams:
    """Parameters of the iCPG (paper eq. 2 and 4).

    ψ_ω and ψ_ρ are the paper's simulation values (Sec. IV). Every other value is unpublished (they
    are in the paywalled ACPG papers of Sharifi et al.) and is an **assumption** of this project,
    chosen so that gait frequencies of 1.5–2.3 rad/s are natural and ω_max is reachable only through
    the barrier.

    Units: ω in rad/s (rate of the gait phase), ρ in degrees of peak-to-peak hip excursion (ρ = the
    nominal 36.6° reproduces the reference gait; the knee scales with the same factor), E in J.
    """

    #: Ω, steady-state gait frequency with no interaction energy (rad/s). Assumption.
    omega_ss: float = bounded(1.5, 0.0, 10.0, "rad/s", low_open=True)
    #: A_ρ, steady-state amplitude (deg of hip peak-to-peak). Assumption: the nominal gait's.
    amplitude_ss: float = bounded(NOMINAL_HIP_AMPLITUDE_DEG, 0.0, 180.0, "deg", low_open=True)
    #: γ_ω (1/s). With the paper's γ/4 form the ω dynamics are critically damped with time constant
    #: 2/γ = 0.25 s: a step in E_eff is 90 % done in about 1 s, well inside one gait cycle
    #: (2.7–4.2 s at 1.5–2.3 rad/s). Assumption.
    gamma_omega: float = bounded(8.0, 0.0, 1000.0, "1/s", low_open=True)
    #: γ_ρ (1/s). Assumption: the same as γ_ω.
    gamma_rho: float = bounded(8.0, 0.0, 1000.0, "1/s", low_open=True)
    #: ψ_ω (rad/s per J), paper Sec. IV (simulation).
    psi_omega: float = bounded(0.0072, -1.0, 1.0, "rad/s per J")
    #: ψ_ρ (deg per J), paper Sec. IV (simulation); the paper gives no unit for ρ.
    psi_rho: float = bounded(0.0096, -10.0, 10.0, "deg per J")
    #: k_ω, barrier gain (rad/s² per unit log). Assumption.
    k_omega: float = bounded(50.0, 0.0, 1e4, "rad/s²")
    #: k_ρ, barrier gain (deg/s² per unit log). Assumption.
    k_rho: float = bounded(200.0, 0.0, 1e5, "deg/s²")
    #: ω_th+, barrier threshold (rad/s). Assumption.
    omega_threshold: float = bounded(2.6, 0.0, 10.0, "rad/s", low_open=True)
    #: ω_max (rad/s). Assumption.
    omega_max: float = bounded(3.0, 0.0, 10.0, "rad/s", low_open=True)
    #: ρ_th+ (deg): +10 % over nominal. Assumption; ACPG on Indego changed amplitude by up to +14 %.
    rho_threshold: float = bounded(1.10 * NOMINAL_HIP_AMPLITUDE_DEG, 0.0, 180.0, "deg", low_open=True)
    #: ρ_max (deg): +20 % over nominal. Assumption.
    rho_max: float = bounded(1.20 * NOMINAL_HIP_AMPLITUDE_DEG, 0.0, 180.0, "deg", low_open=True)
    #: η_ij, coupling constant of every adjacent pair (1/s). The paper writes the coupling as
    #: +η sin(φ_i − φ_j − φ_ij); for that sign the locked state φ_i − φ_j = φ_ij is stable only when
    #: η < 0, hence the negative default.
    coupling: float = bounded(-2.0, -100.0, 100.0, "1/s")
    #: Desired phase of each joint relative to the gait (rad), order ``JOINTS``; φ_ij = off_i − off_j.
    phase_offsets: tuple[float, float, float, float] = (0.0, math.pi, 0.0, math.pi)
    #: Integration step (s): at most 50 ms for stable integration, at least 0.1 ms (a finer step
    #: multiplies the work of every agent period).
    dt: float = bounded(0.002, 1e-4, 0.05, "s")
    #: Distance below ω_max / ρ_max at which the projection guard holds the state.
    guard_margin: float = bounded(1e-6, 0.0, 1.0, low_open=True)

    def __post_init__(self) -> None:
        check_bounds(self)
        require_less(self, "omega_threshold", "omega_max")
        require_less(self, "rho_threshold", "rho_max")
        require_less(self, "omega_ss", "omega_threshold")
        require_less(self, "amplitude_ss", "rho_threshold")
        offsets = self.phase_offsets
        if not (isinstance(offsets, tuple) and len(offsets) == len(JOINTS)
                and all(is_real(x) and abs(x) <= 2 * math.pi for x in offsets)):
            raise ConfigError(f"ICPGParams.phase_offsets must be {len(JOINTS)} real numbers in [-2π, 2π] "
                              f"(got {offsets!r})")

    def replace(self, **changes: float) -> ICPGParams:
        """A copy with ``changes`` applied (validated)."""
        return replace_checked(self, **changes)

    def steady_state_frequency(self, e_eff: float) -> float:
        """ω the dynamics settle at for a constant E_eff below the barrier threshold (rad/s)."""
        return self.omega_ss + self.psi_omega * e_eff

    def energy_for_frequency(self, omega: float) -> float:
        """The constant E_eff (J) whose steady state is ``omega`` (below the threshold)."""
        return (omega - self.omega_ss) / self.psi_omega


def barrier(x: float, threshold: float, maximum: float, gain: float) -> float:
    """Step-activated log deceleration ``gain·u(x − th)·log((max − x)/(max − th))`` with a floored log."""
    if x <= threshold:
        return 0.0
    arg = (maximum - x) / (maximum - threshold)
    return gain * math.log(max(arg, LOG_ARG_FLOOR))


def frequency_acceleration(omega: float, omega_dot: float, e_eff: float, p: ICPGParams) -> float:
    """ω̈ of equation (2) (rad/s²)."""
    g = p.gamma_omega
    drive = g * (0.25 * g * (p.omega_ss + p.psi_omega * e_eff - omega) - omega_dot)
    return drive + barrier(omega, p.omega_threshold, p.omega_max, p.k_omega)


def amplitude_acceleration(rho: float, rho_dot: float, e_eff: float, p: ICPGParams) -> float:
    """ρ̈ of equation (2) (deg/s²)."""
    g = p.gamma_rho
    drive = g * (0.25 * g * (p.amplitude_ss + p.psi_rho * e_eff - rho) - rho_dot)
    return drive + barrier(rho, p.rho_threshold, p.rho_max, p.k_rho)


def _offset_matrix(offsets: tuple[float, ...]) -> np.ndarray:
    off = np.asarray(offsets, dtype=float)
    return off[:, None] - off[None, :]


def _adjacency() -> np.ndarray:
    adj = np.zeros((len(JOINTS), len(JOINTS)))
    for i, j in COUPLED_PAIRS:
        adj[i, j] = adj[j, i] = 1.0
    return adj


def phase_velocity(phi: np.ndarray, omega: float, p: ICPGParams, *, _adj=None, _off=None) -> np.ndarray:
    """φ̇_i = ω + Σ_j η_ij sin(φ_i − φ_j − φ_ij) over the adjacent pairs (rad/s)."""
    adj = _adjacency() if _adj is None else _adj
    off = _offset_matrix(p.phase_offsets) if _off is None else _off
    diff = phi[:, None] - phi[None, :] - off
    return omega + p.coupling * np.sum(adj * np.sin(diff), axis=1)


@dataclass
class ICPGState:
    """The iCPG's integrated state; ``omega_ddot`` is the last step's ω̈ (used by the reward)."""

    omega: float
    omega_dot: float
    rho: float
    rho_dot: float
    phase: np.ndarray = field(default_factory=lambda: np.zeros(len(JOINTS)))
    omega_ddot: float = 0.0

    def copy(self) -> ICPGState:
        return ICPGState(self.omega, self.omega_dot, self.rho, self.rho_dot, self.phase.copy(), self.omega_ddot)


class ICPG:
    """The iCPG integrator and its Fourier joint references for left/right hip and knee.

    >>> cpg = ICPG(ICPGParams())
    >>> cpg.advance(e_eff=10.0, duration=1.0)
    >>> q = cpg.joint_references()   # rad, order JOINTS, knee flexion negative (gait.py)
    """

    def __init__(self, params: ICPGParams | None = None, gaits: tuple[FourierGait, ...] | None = None) -> None:
        self.params = params or ICPGParams()
        self.gaits = gaits or (HIP, HIP, KNEE, KNEE)
        if len(self.gaits) != len(JOINTS):
            raise ConfigError(f"ICPG needs one FourierGait per joint {JOINTS}")
        self._adj = _adjacency()
        self._off = _offset_matrix(self.params.phase_offsets)
        # Fourier coefficients a_ik, b_ik of eq. (4): the gait fit divided by the nominal amplitude, so
        # that q = ξ + ρ Σ(...) with ρ in degrees reproduces the fit at ρ = the nominal amplitude.
        self._xi = np.array([g.a0 for g in self.gaits])
        n = max(g.n_harmonics for g in self.gaits)
        self._a = np.zeros((len(JOINTS), n))
        self._b = np.zeros((len(JOINTS), n))
        for i, g in enumerate(self.gaits):
            self._a[i, : g.n_harmonics] = np.asarray(g.a) / NOMINAL_HIP_AMPLITUDE_DEG
            self._b[i, : g.n_harmonics] = np.asarray(g.b) / NOMINAL_HIP_AMPLITUDE_DEG
        self._k = np.arange(1, n + 1, dtype=float)
        off = self.params.phase_offsets
        self._pairs = tuple((i, j, off[i] - off[j]) for i, j in COUPLED_PAIRS)
        self._native_for: ICPGParams | None = None
        self.state = self.initial_state()

    def __getstate__(self) -> dict:
        # the C rollout's buffers hold ctypes pointers: rebuilt on the next rollout
        return {k: v for k, v in self.__dict__.items() if k != "_native_out"} | {"_native_for": None}

    def initial_state(self, phase: float = 0.0) -> ICPGState:
        """Rest at Ω and A_ρ with every joint at its desired offset from gait phase ``phase``."""
        p = self.params
        return ICPGState(p.omega_ss, 0.0, p.amplitude_ss, 0.0, phase + np.asarray(p.phase_offsets, float))

    def reset(self, phase: float = 0.0, state: ICPGState | None = None) -> None:
        self.state = state.copy() if state is not None else self.initial_state(phase)

    def step(self, e_eff: float) -> None:
        """Advance one integration step ``dt`` with effective energy ``e_eff`` (J)."""
        self.rollout(e_eff, 1)

    def rollout(self, e_eff: float, n: int, references: bool = False) -> dict[str, np.ndarray]:
        """Hold ``e_eff`` (J) for ``n`` steps; returns the state after each step as arrays:
        ``omega``, ``omega_ddot``, ``rho`` (n,) and ``phase`` (n, 4), and with ``references`` also
        ``references`` (n, 4), :meth:`joint_references` of each step's phase and amplitude."""
        if not math.isfinite(e_eff):
            raise ValueError(f"ICPG.step: E_eff must be finite (got {e_eff!r})")
        return self._rollout_native(e_eff, n, references)

    def _rollout_native(self, e_eff: float, n: int, references: bool = False) -> dict[str, np.ndarray]:
        """Eq. (2) by semi-implicit Euler and eq. (4) of each step, in C (csrc/icpg.c; its Python
        statement from the per-term functions above is the tests' oracle, tests/oracle/icpg.py)."""
        p = self.params
        if self._native_for is not p:  # the parameter vector, in the order of icpg.c's enum
            self._native_p = np.array([p.dt, p.omega_ss, p.amplitude_ss, p.gamma_omega, p.gamma_rho, p.psi_omega,
                                       p.psi_rho, p.k_omega, p.k_rho, p.omega_threshold, p.omega_max,
                                       p.rho_threshold, p.rho_max, p.coupling, p.guard_margin, LOG_ARG_FLOOR])
            if len(self._native_p) != native.LIB.exo_icpg_param_count():
                raise RuntimeError("exo_hri_bench._native is stale (iCPG parameters); reinstall (pip install -e .)")
            self._native_pairs = (np.array([i for i, _, _ in self._pairs], np.int32),
                                  np.array([j for _, j, _ in self._pairs], np.int32),
                                  np.array([o for _, _, o in self._pairs], float))
            self._native_out = None
            self._native_for = p
        if self._native_out is None or len(self._native_out[0][1]) < n:  # buffers (and their pointers) kept
            cap = max(n, 32)
            out = (np.empty(5 + len(JOINTS)), np.empty(cap), np.empty(cap), np.empty(cap), np.empty((cap, len(JOINTS))))
            refs = np.empty((cap, len(JOINTS)))  # eq. (4) of the rolled-out phases
            pi, pj, po = self._native_pairs
            ptr = native.pointer
            block = _IcpgBlock(p=ptr(self._native_p), n_pairs=len(po), pair_i=ptr(pi, native.INTS),
                               pair_j=ptr(pj, native.INTS), pair_off=ptr(po), s=ptr(out[0]), out_w=ptr(out[1]),
                               out_wdd=ptr(out[2]), out_r=ptr(out[3]), out_phase=ptr(out[4]), n_joints=len(JOINTS),
                               n_harm=self._a.shape[1], a=ptr(self._a), b=ptr(self._b), xi=ptr(self._xi),
                               refs=ptr(refs))
            self._native_out = (out, block, ctypes.byref(block), refs)
        (buf, w, wdd, r, phase), _, block, refs = self._native_out
        s = self.state
        buf[:5] = s.omega, s.omega_dot, s.rho, s.rho_dot, s.omega_ddot
        buf[5:] = s.phase
        native.LIB.exo_icpg_block(block, e_eff, n, references)
        s.omega, s.omega_dot, s.rho, s.rho_dot, s.omega_ddot = buf[:5].tolist()
        s.phase = buf[5:].copy()
        out = {"omega": w[:n].copy(), "omega_ddot": wdd[:n].copy(), "rho": r[:n].copy(), "phase": phase[:n].copy()}
        if references:
            out["references"] = refs[:n].copy()
        return out

    def advance(self, e_eff: float, duration: float) -> None:
        """Hold ``e_eff`` for ``duration`` seconds (rounded to whole steps)."""
        for _ in range(max(1, round(duration / self.params.dt))):
            self.step(e_eff)

    @property
    def gait_phase(self) -> float:
        """The left hip's phase wrapped to [0, 2π): the gait-cycle position s = φ / 2π."""
        return float(self.state.phase[0] % _TWO_PI)

    def joint_references(self, phase: np.ndarray | None = None, rho: float | np.ndarray | None = None) -> np.ndarray:
        """Eq. (4): reference joint angles (rad), order ``JOINTS``; ``phase`` of shape (4,) or (n, 4)
        with ``rho`` scalar or (n,) gives (4,) or (n, 4). In C (csrc/icpg.c, as the rollout's
        references; the numpy statement is the tests' oracle, tests/oracle/icpg.py)."""
        phi = self.state.phase if phase is None else np.asarray(phase, float)
        r = self.state.rho if rho is None else np.asarray(rho, float)
        rows = np.ascontiguousarray(np.atleast_2d(phi), dtype=float)
        n = len(rows)
        rhos = np.ascontiguousarray(np.broadcast_to(np.asarray(r, float), (n,)), dtype=float)
        out = np.empty((n, len(JOINTS)))
        ptr = native.pointer
        native.LIB.exo_fourier_references(n, len(JOINTS), self._a.shape[1], ptr(rows), ptr(rhos), ptr(self._a),
                                          ptr(self._b), ptr(self._xi), ptr(out))
        return out[0] if np.ndim(phi) == 1 else out

    def joint_reference_velocities(self) -> np.ndarray:
        """Time derivative of eq. (4) along the current state (rad/s), for PD feed-forward."""
        s, p = self.state, self.params
        phi_dot = phase_velocity(s.phase, s.omega, p, _adj=self._adj, _off=self._off)
        cos_h, sin_h = harmonics(s.phase, self._a.shape[1])
        series = np.sum(self._a * cos_h + self._b * sin_h, axis=1)
        d_series = np.sum(self._k * (-self._a * sin_h + self._b * cos_h), axis=1)
        return s.rho_dot * series + s.rho * d_series * phi_dot


def harmonics(phi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """cos(h·φ) and sin(h·φ) for h = 1..n, shape ``phi.shape + (n,)``, from one cosine and sine of φ
    by the angle-addition recurrence (a rounding error of a few ulp at h = 8, against 2n calls of
    cos and sin). csrc/icpg.c runs the same products in the same order."""
    c1, s1 = np.cos(phi), np.sin(phi)
    cos_h, sin_h = np.empty(np.shape(phi) + (n,)), np.empty(np.shape(phi) + (n,))
    cos_h[..., 0], sin_h[..., 0] = c1, s1
    for h in range(1, n):
        cos_h[..., h] = cos_h[..., h - 1] * c1 - sin_h[..., h - 1] * s1
        sin_h[..., h] = sin_h[..., h - 1] * c1 + cos_h[..., h - 1] * s1
    return cos_h, sin_h
