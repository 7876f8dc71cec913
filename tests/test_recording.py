"""Recording and replay (issue 19): an episode recorded through RecordingDevice, fed back through
ReplayExo to a fresh estimator, reproduces τ̂, q̇ and E exactly; the same session recorded twice gives
byte-identical MCAP files; metadata never holds a key; CSV export."""

from __future__ import annotations

import numpy as np
import pytest

from exo_hri_bench.control.episode import Episode, LoopConfig
from exo_hri_bench.device.recording import (
    RecordingDevice,
    ReplayExo,
    SessionRecorder,
    export_csv,
    read_metadata,
    read_topic,
)
from exo_hri_bench.estimation.exo_dynamics import ExoDynamics
from exo_hri_bench.estimation.inverse_dynamics import InverseDynamicsEstimator
from exo_hri_bench.icpg.rewards import RewardConfig
from exo_hri_bench.model.physics import make_physics
from exo_hri_bench.model.scene import SceneConfig
from exo_hri_bench.specs.taskspec import load_task


def _record(path, periods: int = 12):
    spec = load_task("strong_muscle")
    physics = make_physics(SceneConfig(user=spec.user.body))
    loop = Episode(physics, spec.user, LoopConfig(warmup_s=0.5), RewardConfig())
    with SessionRecorder(path, {"task": "strong_muscle", "seed": "3"}) as rec:
        loop.device = RecordingDevice(loop.device, rec)
        loop.reset((2.0,), 2.0, np.random.default_rng(3))
        for _ in range(periods):
            loop.run_agent_period(loop.energy_used)  # the ACPG
            rec.write("/controller/estimate", loop.time_s, {"tau": loop.tau_est.tolist(), "energy": loop.energy})
    return loop, spec


def test_replay_through_a_fresh_estimator_reproduces_the_session(tmp_path):
    path = tmp_path / "session.mcap"
    loop, spec = _record(path)
    replay = ReplayExo(path)
    est = InverseDynamicsEstimator(ExoDynamics(spec.user.body, floating=True), LoopConfig().sensor_config())
    taus, energies = [], []
    while replay.remaining:
        t, values = replay.exchange(np.zeros((20, 4)))
        tau, _, energy = est.update_block(t, values)
        taus.append(tau)
        energies.append(np.add.reduce(energy, axis=1))
    rec = loop.record()
    n = len(rec["t"])
    tau_replayed, e_replayed = np.vstack(taus)[-n:], np.concatenate(energies)[-n:]
    np.testing.assert_array_equal(tau_replayed, rec["tau_hri_est"])
    np.testing.assert_array_equal(est.joint_velocities, loop.estimator.joint_velocities)
    # E as the controller reports it: relative to the energy at the end of the warm-up
    np.testing.assert_array_equal(e_replayed - loop._e_base, rec["energy"])
    assert replay.max_command_deviation > 0  # zeros are not the recorded commands
    estimates = read_topic(path, "/controller/estimate")
    assert len(estimates) == 12 and estimates[-1][1]["energy"] == loop.energy


def test_the_same_session_gives_the_same_bytes(tmp_path):
    _record(tmp_path / "a.mcap", periods=4)
    _record(tmp_path / "b.mcap", periods=4)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    meta = read_metadata(tmp_path / "a.mcap")
    assert meta["task"] == "strong_muscle" and "package" in meta


def test_metadata_refuses_secrets(tmp_path):
    with pytest.raises(ValueError, match="secrets"):
        SessionRecorder(tmp_path / "x.mcap", {"psk_key": "00"})


def test_csv_export(tmp_path):
    _record(tmp_path / "s.mcap", periods=2)
    files = {p.name: p for p in export_csv(tmp_path / "s.mcap", tmp_path / "csv")}
    assert {"exo_samples.csv", "exo_commands.csv", "controller_estimate.csv"} <= set(files)
    lines = files["exo_samples.csv"].read_text().splitlines()
    assert lines[0].startswith("log_time_ns,t,values_0") and len(lines) == 1 + 20 * (2 + 5)  # + 0.5 s warm-up
