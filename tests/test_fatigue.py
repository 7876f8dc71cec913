"""3CC-r muscle fatigue: the model's equations (tests/oracle/fatigue.py, which the compiled plant is
held to in tests/test_compiled_plant.py) behave as the model says."""

import numpy as np
import pytest
from oracle import fatigue as fatigue_oracle

from exo_hri_bench.user.fatigue import FatigueConfig, MuscleFatigue


def _run(model, target, seconds, dt=0.005):
    out = None
    for _ in range(round(seconds / dt)):
        out = fatigue_oracle.step(model, target, dt)
    return out


def test_fresh_muscle_tracks_a_target_within_a_second():
    m = MuscleFatigue(3)
    a = _run(m, np.array([0.2, 0.5, 1.0]), 1.0)
    assert a == pytest.approx([0.2, 0.5, 1.0], abs=0.02)


def _tired():
    m = MuscleFatigue(1)
    trace = [_run(m, np.ones(1), 10.0)[0] for _ in range(12)]  # 120 s at maximal effort
    return m, trace


@pytest.mark.slow
def test_sustained_full_effort_fatigues():
    m, trace = _tired()
    assert all(b < a for a, b in zip(trace[1:], trace[2:], strict=False))  # keeps declining
    assert trace[-1] < 0.5 and m.fatigued[0] > 0.5
    assert m.active[0] + m.resting[0] + m.fatigued[0] == pytest.approx(1.0)


@pytest.mark.slow
def test_rest_recovers_r_times_faster_than_light_work():
    cfg = FatigueConfig()
    rested, _ = _tired()
    f0 = rested.fatigued[0]
    _run(rested, np.zeros(1), 20.0)
    # at rest M_F decays at r·R: the analytic exponential, to the Euler step's accuracy
    assert rested.fatigued[0] == pytest.approx(f0 * np.exp(-cfg.rest_recovery_factor * cfg.recovery_rate * 20.0),
                                               rel=1e-3)
    working, _ = _tired()
    _run(working, np.full(1, 0.05), 20.0)  # light work: recovery only at R, and still fatiguing
    assert (f0 - rested.fatigued[0]) > 10 * (f0 - working.fatigued[0])


@pytest.mark.slow
def test_low_effort_barely_fatigues():
    m = MuscleFatigue(1)
    a = _run(m, np.full(1, 0.1), 120.0)
    assert a[0] == pytest.approx(0.1, abs=0.01)


def test_invalid_settings():
    with pytest.raises(ValueError, match="fatigue_rate"):
        FatigueConfig(fatigue_rate=0.0)
    with pytest.raises(ValueError, match="too long"):
        fatigue_oracle.step(MuscleFatigue(1), np.ones(1), 0.2)
