"""Estimator trials and metrics behind ``exo-hri-bench bench estimator``.

A trial: the exo's PD follows the nominal iCPG gait (E_eff = 0, so ω = Ω) while the user pulls
toward their own desired gait (:class:`exo_hri_bench.user.interacting.GaitIntentUser`) — a faster one — so the
cuffs carry real interaction. Every physics step is one 200 Hz sensor sample. Ground truth is the cuff
forces' generalized torque on the exo joints (:meth:`ExoHRIPhysics.interaction_torques`), taken from
the same simulator state the sample describes.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field

import numpy as np

from exo_hri_bench.estimation.exo_dynamics import ExoDynamics, ModelMismatch
from exo_hri_bench.estimation.inverse_dynamics import InverseDynamicsEstimator
from exo_hri_bench.estimation.learned import LearnedEstimator
from exo_hri_bench.estimation.sensors import SensorConfig, SensorModel
from exo_hri_bench.icpg.energy import cumulative_energy
from exo_hri_bench.model.anthropometry import UserConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.perf.nominal_gait import NominalGait
from exo_hri_bench.simulator.device import SimulatedExo
from exo_hri_bench.user.interacting import GaitIntentUser, IntentConfig

#: Users of the benchmark trials: strength factor and desired frequency (rad/s).
TRIAL_USERS = {"weak": UserConfig(strength=0.3), "strong": UserConfig(strength=1.0)}
WARMUP_S = 1.0  # filter settling and gait start-up are excluded from the metrics
#: Samples per estimator call in the physics tasks: one 100 ms agent period at 200 Hz.
AGENT_PERIOD_SAMPLES = 20


@dataclass
class Trial:
    """Time series of one trial at the sensor rate; joints in joints.JOINTS order."""

    t: np.ndarray
    tau_true: np.ndarray
    tau_est: np.ndarray
    qdot_true: np.ndarray
    energy_est: np.ndarray
    update_s: list[float] = field(default_factory=list)
    # the raw sensor stream, for training a learned estimator
    samples: list = field(default_factory=list)


def run_trial(user: UserConfig, sensors: SensorConfig, duration_s: float = 10.0, seed: int = 0,
              mismatch: ModelMismatch | None = None, mode: str = "treadmill", estimator=None,
              intent: IntentConfig | None = None, keep_samples: bool = False, block: int | None = None) -> Trial:
    """Simulate one trial and stream its samples through ``estimator`` (default: inverse dynamics).

    With ``block``, the samples reach the estimator ``block`` at a time through ``update_block`` (as
    the physics tasks feed it, one agent period per call); ``Trial.update_s`` then holds each call's
    cost divided by its samples."""
    cfg = SceneConfig(user=user, mode=mode)
    physics = make_physics(cfg)
    exo = SimulatedExo(physics, SensorModel(sensors, np.random.default_rng(seed)))
    if estimator is None:
        estimator = InverseDynamicsEstimator(ExoDynamics(user, floating=mode == "treadmill", mismatch=mismatch),
                                             sensors)
    estimator.reset()
    gait = NominalGait(physics, dt=sensors.dt)  # the device's controller runs at the sensor rate
    human = GaitIntentUser(physics, intent or IntentConfig())
    n = round(duration_s / sensors.dt)
    out = {k: np.zeros((n, 4)) for k in ("tau_true", "tau_est", "qdot_true", "energy_est")}
    times, samples, costs = np.arange(n) * sensors.dt, [], []
    pending: list = []
    for i in range(n):
        exo.write(gait.next_targets())
        exo.advance(lambda _: human.control())
        sample = exo.read()
        out["tau_true"][i], out["qdot_true"][i] = exo.ground_truth()
        if keep_samples:
            samples.append(sample)
        if block is None:
            t0 = time.perf_counter()
            est = estimator.update(sample)
            costs.append(time.perf_counter() - t0)
            out["tau_est"][i], out["energy_est"][i] = est.torque, est.energy
            continue
        pending.append(sample)
        if len(pending) == block or i == n - 1:
            t_block, values = np.array([s.t for s in pending]), np.array([s.values for s in pending])
            t0 = time.perf_counter()
            tau, _, energy = estimator.update_block(t_block, values)
            costs.append((time.perf_counter() - t0) / len(pending))
            out["tau_est"][i + 1 - len(pending): i + 1], out["energy_est"][i + 1 - len(pending): i + 1] = tau, energy
            pending = []
    return Trial(times, out["tau_true"], out["tau_est"], out["qdot_true"], out["energy_est"], costs[1:], samples)


def trial_metrics(tr: Trial, warmup_s: float = WARMUP_S) -> dict[str, float]:
    """NRMSE (RMSE / peak-to-peak of the truth, joints pooled), RMSE, correlation, lag and energy error."""
    m = tr.t >= warmup_s
    true, est = tr.tau_true[m], tr.tau_est[m]
    err = est - true
    rmse = float(np.sqrt(np.mean(err**2)))
    ptp = float(true.max() - true.min())
    corr = float(np.corrcoef(true.ravel(), est.ravel())[0, 1])
    dt = float(tr.t[1] - tr.t[0])
    lag_ms = _lag_ms(true, est, dt)
    e_true = cumulative_energy(tr.tau_true[m], tr.qdot_true[m], dt).sum(axis=1)
    e_est = (tr.energy_est[m] - tr.energy_est[m][0]).sum(axis=1)
    scale = max(float(np.max(np.abs(e_true))), 1e-9)
    return {
        "nrmse": rmse / ptp if ptp > 0 else float("nan"),
        "rmse_nm": rmse,
        "correlation": corr,
        "lag_ms": lag_ms,
        "energy_error_pct": 100.0 * abs(float(e_est[-1] - e_true[-1])) / scale,
        "energy_true_j": float(e_true[-1]),
        "energy_est_j": float(e_est[-1]),
    }


def _lag_ms(true: np.ndarray, est: np.ndarray, dt: float, max_s: float = 0.1) -> float:
    """Delay of ``est`` behind ``true`` (ms) at the cross-correlation peak, refined to a fraction of a
    sample by a parabola through the peak and its neighbours; negative means ``est`` leads."""
    a, b = true - true.mean(0), est - est.mean(0)
    n, kmax = len(a), int(max_s / dt)
    lags = np.arange(-kmax, kmax + 1)
    # mean over the overlap (not the sum), so fewer overlapping samples at long lags bias nothing
    xc = np.array([np.mean(a[: n - k] * b[k:]) if k >= 0 else np.mean(a[-k:] * b[: n + k]) for k in lags])
    i = int(np.argmax(xc))
    shift = 0.0
    if 0 < i < len(xc) - 1:
        den = xc[i - 1] - 2 * xc[i] + xc[i + 1]
        shift = 0.5 * (xc[i - 1] - xc[i + 1]) / den if den != 0 else 0.0
    return float((lags[i] + shift) * dt * 1e3)


def bench_estimator(duration_s: float = 10.0, seed: int = 0, learned: bool = False) -> dict:
    """The estimator benchmark: weak and strong users, noise-free and realistic sensors."""
    results: dict = {"duration_s": duration_s, "users": {k: v.strength for k, v in TRIAL_USERS.items()}}
    costs: list[float] = []
    for label, sensors in (("noise_free", SensorConfig.noise_free()), ("realistic", SensorConfig.realistic())):
        per_user = {}
        for name, user in TRIAL_USERS.items():
            tr = run_trial(user, sensors, duration_s=duration_s, seed=seed)
            per_user[name] = trial_metrics(tr)
            costs += tr.update_s
        results[label] = pool_users(per_user)
    if learned:
        results["learned"] = bench_learned(duration_s=duration_s, seed=seed)
    # Cost per sample. The headline follows `bench physics`' convention (the component alone, in a
    # tight loop) and the tasks' call pattern: a recorded stream replayed through update_block one
    # 100 ms agent period (20 samples) at a time. The same inside the simulation loop, where the
    # physics between calls leaves the caches cold, and one sample per call, are reported beside it.
    weak, realistic = TRIAL_USERS["weak"], SensorConfig.realistic()
    results["us_per_update"] = replay_cost(weak, realistic, seed=seed, block=AGENT_PERIOD_SAMPLES)
    results["us_per_update_streamed"] = replay_cost(weak, realistic, seed=seed)
    in_loop = [c for user in TRIAL_USERS.values()
               for c in run_trial(user, realistic, duration_s=duration_s, seed=seed,
                                  block=AGENT_PERIOD_SAMPLES).update_s]
    results["us_per_update_in_loop"] = statistics.median(in_loop) * 1e6
    results["us_per_update_streamed_in_loop"] = statistics.median(costs) * 1e6
    return results


def replay_cost(user: UserConfig, sensors: SensorConfig, seed: int = 0, repeats: int = 21,
                block: int | None = None) -> float:
    """Median µs per update when a recorded 2 s stream is replayed in a tight loop (no physics in
    between, so caches stay warm): the estimator's own cost, apart from the simulator's. With
    ``block``, samples go through ``update_block`` that many at a time (as the physics tasks do,
    one agent period per block; the numbers equal one by one to rounding)."""
    tr = run_trial(user, sensors, duration_s=2.0, seed=seed, keep_samples=True)
    est = InverseDynamicsEstimator(ExoDynamics(user), sensors)
    times = np.array([s.t for s in tr.samples])
    values = np.array([s.values for s in tr.samples])
    per = []
    for _ in range(repeats):
        est.reset()
        t0 = time.perf_counter()
        if block:
            for a in range(0, len(times), block):
                est.update_block(times[a:a + block], values[a:a + block])
        else:
            for sample in tr.samples:
                est.update(sample)
        per.append((time.perf_counter() - t0) / len(tr.samples))
    return statistics.median(per) * 1e6


def pool_users(per_user: dict[str, dict]) -> dict:
    keys = ("nrmse", "rmse_nm", "correlation", "lag_ms", "energy_error_pct")
    out = {k: max(v[k] for v in per_user.values()) if k != "correlation" else min(v[k] for v in per_user.values())
           for k in keys}
    out["per_user"] = per_user
    return out


#: Training users: strengths and desired frequencies distinct from the benchmark's weak/strong users.
TRAINING_SET = ((0.5, 1.7, 11), (0.8, 2.0, 12), (0.65, 1.9, 13), (1.2, 1.6, 14))


def training_streams(duration_s: float, sensors: SensorConfig, seed: int) -> list:
    streams = []
    for strength, w_d, s in TRAINING_SET:
        tr = run_trial(UserConfig(strength=strength), sensors, duration_s=duration_s, seed=seed + s,
                       intent=IntentConfig(desired_frequency=w_d), keep_samples=True)
        streams.append((tr.samples, tr.tau_true))
    return streams


def bench_learned(duration_s: float = 10.0, seed: int = 0) -> dict:
    """Train on the training users (realistic sensors), score on the benchmark's weak and strong users."""
    sensors = SensorConfig.realistic()
    est = LearnedEstimator(ExoDynamics(UserConfig()), sensors)
    info = est.fit(training_streams(duration_s, sensors, seed))
    per_user = {name: trial_metrics(run_trial(user, sensors, duration_s=duration_s, seed=seed, estimator=est))
                for name, user in TRIAL_USERS.items()}
    out = pool_users(per_user)
    out["training"] = {**info, "users": [dict(strength=s, desired_frequency=w) for s, w, _ in TRAINING_SET]}
    return out
