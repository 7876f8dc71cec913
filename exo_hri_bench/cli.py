"""The ``exo-hri-bench`` command line."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import click

from exo_hri_bench.cli_types import FiniteRange, seed_list_param, training_seeds
from exo_hri_bench.cli_types import out_dir_param as _out_dir
from exo_hri_bench.leaderboard import DEFAULT_BUDGET, EVAL_EPISODES, SEEDS
from exo_hri_bench.model.anthropometry import HEIGHT_RANGE_M, MASS_RANGE_KG, STRENGTH_RANGE
from exo_hri_bench.perf.diagnostics import ALIGNMENT_FAMILIES, ALIGNMENT_SPEARMAN_TARGET, INTENT_AUC_TARGET

#: Seeds are what numpy's and torch's generators take: whole numbers in [0, 2^32).
SEED = click.IntRange(0, 2**32 - 1)
#: Options every benchmark shares.
_json_flag = click.option("--json", "as_json", is_flag=True, help="Print JSON.")
_seed_option = click.option("--seed", type=SEED, default=0, show_default=True)


def _out_file(suffixes: tuple[str, ...]):
    def check(ctx, param, value):
        path = Path(value)
        if path.suffix.lower() not in suffixes:
            raise click.BadParameter(f"must end in {' or '.join(suffixes)} (got {value!r})")
        _out_dir(ctx, param, str(path.parent))
        if path.is_dir():
            raise click.BadParameter(f"{value!r} is a folder")
        return str(path)
    return check


def _budgets(value: str | None) -> list[int] | None:
    """--budgets: distinct whole numbers of env steps in [0, 1e8], comma-separated."""
    if value is None:
        return None
    from exo_hri_bench.validation import distinct_ints

    try:
        return distinct_ints(value, 0, 10**8, "budgets (env steps)")
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from exc


def _names(kind: str):
    """A comma-separated list of names: none empty, none twice."""
    def check(ctx, param, value):
        if value is None:
            return None
        names = [n.strip() for n in value.split(",")]
        if not value.strip() or not all(names):
            raise click.BadParameter(f"must list {kind} names separated by commas (got {value!r})")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise click.BadParameter(f"lists {', '.join(twice)} more than once")
        return names
    return check


@click.group()
@click.option("-v", "--verbose", is_flag=True, help="Log progress messages.")
def main(verbose: bool) -> None:
    """exo-hri-bench: personalizing exoskeleton gait with iCPGs and RL."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(message)s")


@main.command()
@click.option("--scenario", type=click.Choice(["weak", "strong"]), required=True)
@click.option("--out", "out_dir", callback=_out_dir, required=True, help="Output folder.")
@click.option("--trials", type=click.IntRange(1, 10_000), default=30, show_default=True)
@click.option("--seed", type=SEED, default=10, show_default=True, help="The paper's seed is 10.")
@click.option("--train-episodes", default="5", show_default=True,
              help="TD3 training episodes of 300 steps (the paper's protocol is 5); several, comma-separated "
                   "(5,20,100), run the reproduction at each into episodes_<N>/ and write the learning curve "
                   "(curve.json, learning_curve.png).")
@click.option("--train-steps", type=click.IntRange(1, 10**8), default=None,
              help="Exact TD3 training steps (overrides --train-episodes), e.g. for a smoke run.")
@click.option("--action-mode", type=click.Choice(["energy", "gain", "residual"]), default="energy", show_default=True,
              help="The env's action mode: E_eff in joules (the paper), a log gain on E, or E plus joules.")
@click.option("--td3-seeds", type=click.IntRange(1, 100), default=5, show_default=True,
              help="TD3 training seeds (--seed, --seed + 1, …): the spread of a learner's result.")
@click.option("--seed-list", default=None, callback=seed_list_param,
              help="The training seeds themselves, comma-separated (overrides --td3-seeds; trials still "
                   "derive from --seed).")
@click.option("--residual-j", type=FiniteRange(0.0, 1000.0, min_open=True), default=None,
              help="TD3 as the leaderboard's learners: a correction of at most this many joules around the "
                   "ACPG (default: the paper's TD3, whose action is E_eff).")
@click.option("--also", default="", show_default=False,
              help="Further learners beside TD3, comma-separated (sac, ppo, ddpg): same seeds, budget and "
                   "action (E_eff, or --residual-j's correction).")
@click.option("--no-progress", is_flag=True, help="Hide progress bars.")
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
def reproduce(scenario, out_dir, trials, seed, train_episodes, train_steps, action_mode, td3_seeds, seed_list,
              residual_j, also, no_progress, no_plots) -> None:
    """Reproduce the paper: ACPG, a fixed gain and TD3 on the reduced scenario's test schedule."""
    from exo_hri_bench.learning_curve import format_curve, parse_budgets, reproduce_curve
    from exo_hri_bench.reproduce import format_summary
    from exo_hri_bench.reproduce import reproduce as run

    try:
        budgets = parse_budgets(train_episodes)
        if len(budgets) > 1 and train_steps is not None:
            raise ValueError("--train-steps sets one budget; with several --train-episodes leave it out")
        kwargs = dict(trials=trials, seed=seed, action_mode=action_mode, progress=not no_progress,
                      plots=not no_plots, td3_seeds=td3_seeds, residual_j=residual_j, seed_list=seed_list,
                      also=tuple(a.strip() for a in also.split(",") if a.strip()))
        if len(budgets) > 1:
            curve = reproduce_curve(scenario, out_dir, budgets, **kwargs)
        else:
            results = run(scenario, out_dir, train_steps=train_steps, train_episodes=budgets[0], **kwargs)
    except ValueError as exc:
        _fail(str(exc))
    if len(budgets) > 1:
        click.echo(format_curve(curve))
        click.echo(f"wrote {Path(out_dir) / 'curve.json'} and episodes_<N>/results.json for N in {budgets}")
    else:
        click.echo(format_summary(results))
        click.echo(f"wrote {Path(out_dir) / 'results.json'}")


def _user_options(f):
    for opt in reversed([
        click.option("--height", "height_m", type=FiniteRange(*HEIGHT_RANGE_M), default=1.75, show_default=True,
                     help="Stature (m), one the Indego fits."),
        click.option("--mass", "mass_kg", type=FiniteRange(*MASS_RANGE_KG), default=75.0, show_default=True,
                     help="Body mass (kg)."),
        click.option("--sex", type=click.Choice(["male", "female"]), default="male", show_default=True),
        click.option("--strength", type=FiniteRange(*STRENGTH_RANGE), default=1.0,
                     show_default=True, help="Global muscle strength (1 = healthy adult)."),
        click.option("--mode", type=click.Choice(["treadmill", "suspended"]), default="treadmill", show_default=True),
        click.option("--afo", is_flag=True, help="Add the passive ankle-foot orthoses."),
    ]):
        f = opt(f)
    return f


def _scene(height_m, mass_kg, sex, strength, mode, afo=False):
    from exo_hri_bench.model.anthropometry import UserConfig
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.validation import ConfigError

    try:
        return SceneConfig(user=UserConfig(height_m=height_m, mass_kg=mass_kg, sex=sex, strength=strength), mode=mode,
                           afo=afo)
    except ConfigError as exc:
        _fail(str(exc))


@main.group()
def model() -> None:
    """The physics model: facts and rendering."""


@model.command("info")
@_user_options
@_json_flag
def model_info_cmd(height_m, mass_kg, sex, strength, mode, afo, as_json) -> None:
    """Model dimensions, masses and the simulator-measured peak isometric joint torques."""
    from exo_hri_bench.perf.model_info import model_info
    from exo_hri_bench.validation import ConfigError

    try:
        info = model_info(_scene(height_m, mass_kg, sex, strength, mode, afo))
    except ConfigError as exc:
        _fail(str(exc))
    if _printed_json(info, as_json):
        return
    for key, value in info.items():
        click.echo(f"{key}: {value}")


@model.command("render")
@_user_options
@click.option("--out", callback=_out_file((".mp4",)), default="runs/nominal_gait.mp4", show_default=True)
@click.option("--duration", type=FiniteRange(0.1, 600.0), default=4.0, show_default=True, help="Seconds.")
@click.option("--camera", type=click.Choice(["side", "front"]), default="side", show_default=True)
def model_render_cmd(height_m, mass_kg, sex, strength, mode, afo, out, duration, camera) -> None:
    """Render an MP4 of the model under the nominal gait trajectory (headless: MUJOCO_GL=egl)."""
    from exo_hri_bench.perf.nominal_gait import render_nominal_gait

    path = render_nominal_gait(out, duration_s=duration, camera=camera,
                               cfg=_scene(height_m, mass_kg, sex, strength, mode, afo))
    click.echo(f"wrote {path}")


@main.group()
def bench() -> None:
    """Benchmarks that print numbers (speed targets live here, not in tests)."""


@bench.command("physics")
@click.option("--mode", type=click.Choice(["treadmill", "suspended"]), default="treadmill", show_default=True)
@click.option("--steps", type=click.IntRange(10, 10**7), default=2000, show_default=True)
@click.option("--repeats", type=click.IntRange(1, 1000), default=7, show_default=True)
@_json_flag
def bench_physics_cmd(mode, steps, repeats, as_json) -> None:
    """Raw mj_step cost of the default model (median over repeats, one core)."""
    from exo_hri_bench.model.scene import SceneConfig
    from exo_hri_bench.perf.model_info import bench_physics

    res = bench_physics(SceneConfig(mode=mode), steps=steps, repeats=repeats)
    if as_json:
        click.echo(json.dumps(res, indent=2))
    else:
        click.echo(f"{mode}: mj_step {res['mj_step_us']:.1f} µs (median, random commands), "
                   f"{res['realtime_factor']:.0f}x real time; dm_control walker {res['walker_mj_step_us']:.1f} µs "
                   f"on this machine")
        if res["walking_mj_step_us"]:
            click.echo(f"walking (nominal gait, {res['walking_contacts_mean']:.1f} contacts): mj_step "
                       f"{res['walking_mj_step_us']:.1f} µs, {res['walking_realtime_factor']:.0f}x real time")


@bench.command("integrator")
@click.option("--duration", type=FiniteRange(0.5, 600.0), default=6.0, show_default=True)
@click.option("--refine", type=click.IntRange(2, 100), default=10, show_default=True)
@_seed_option
@_json_flag
def bench_integrator_cmd(duration, refine, seed, as_json) -> None:
    """Accuracy of each MuJoCo integrator at the benchmark step against a finer-step reference."""
    from exo_hri_bench.perf.integrator import integrator_accuracy

    res = integrator_accuracy(duration_s=duration, refine=refine, seed=seed)
    if _printed_json(res, as_json):
        return
    click.echo(f"step {res['timestep_s'] * 1e3:g} ms vs reference {res['reference_timestep_s'] * 1e3:g} ms "
               f"(implicitfast), {duration:g} s nominal gait:")
    for name, row in res["integrators"].items():
        click.echo(f"  {name:13s} angles RMSE {row['angle_rmse_deg']:.3f} deg (max {row['angle_max_err_deg']:.2f}), "
                   f"torque RMSE {row['torque_rmse_nm']:.3f} N m ({100 * row['torque_rmse_over_rms']:.1f} % of RMS), "
                   f"{row['warnings']} warnings")


@bench.command("estimator")
@click.option("--duration", type=FiniteRange(1.0, 600.0), default=10.0, show_default=True,
              help="Trial length (s).")
@_seed_option
@click.option("--learned/--no-learned", default=True, show_default=True, help="Also train and score the learned one.")
@_json_flag
def bench_estimator_cmd(duration, seed, learned, as_json) -> None:
    """Interaction-torque estimation against ground truth on nominal gait trials (weak and strong users)."""
    from exo_hri_bench.perf.estimation import bench_estimator

    res = bench_estimator(duration_s=duration, seed=seed, learned=learned)
    if _printed_json(res, as_json):
        return
    for label in ("noise_free", "realistic", "learned"):
        if label in res:
            r = res[label]
            click.echo(f"{label:<11} nrmse {r['nrmse']:.4f}  rmse {r['rmse_nm']:.2f} N·m  corr {r['correlation']:.4f}  "
                       f"lag {r['lag_ms']:.0f} ms  energy error {r['energy_error_pct']:.1f} %")
    click.echo(f"us_per_update {res['us_per_update']:.1f} (replayed in 20-sample blocks, as the tasks call it); "
               f"one sample per call {res['us_per_update_streamed']:.1f}; inside the simulation loop "
               f"{res['us_per_update_in_loop']:.1f} (blocks) and "
               f"{res['us_per_update_streamed_in_loop']:.1f} (one by one)")


def _task_names() -> list[str]:
    from exo_hri_bench.specs import TASK_FILES

    return sorted(TASK_FILES)


def _task_option(default: str):
    return click.option("--task", type=click.Choice(_task_names()), default=default, show_default=True)


@bench.command("env")
@_task_option("weak_muscle")
@click.option("--episodes", type=click.IntRange(1, 10_000), default=3, show_default=True)
@click.option("--steps", type=click.IntRange(1, 10**6), default=None, help="Agent steps per episode (default: all).")
@click.option("--breakdown", is_flag=True, help="Instead: where an agent period goes (one episode, µs per part).")
@_seed_option
@_json_flag
def bench_env_cmd(task, episodes, steps, breakdown, seed, as_json) -> None:
    """Cost of a physics task, everything included, against raw mj_step of the same model (one core)."""
    from exo_hri_bench.perf.env import bench_env, period_breakdown

    if breakdown:
        res = period_breakdown(task, seed=seed)
        if not _printed_json(res, as_json):
            click.echo(f"{task}: {res['us_per_period']:.0f} µs per agent period")
            for name, us in res["parts_us"].items():
                click.echo(f"  {name:22s} {us:7.0f} µs")
        return
    res = bench_env(task, episodes=episodes, seed=seed, steps=steps)
    if _printed_json(res, as_json):
        return
    click.echo(f"{task}: {res['realtime_factor']:.1f}x real time (env), {res['raw_physics_realtime_factor']:.1f}x "
               f"(raw mj_step); ratio to raw physics {res['ratio_to_raw_physics']:.2f}; "
               f"env step {res['env_step_ms']:.2f} ms; reset {res['reset_s']:.2f} s; dm_control walker "
               f"{res['walker_mj_step_us']:.1f} µs per step (env: {res['cost_in_walker_steps']:.2f} walker steps "
               f"per physics step)")


@bench.command("push")
@_task_option("strong_muscle")
@click.option("--duration", type=FiniteRange(1.0, 600.0), default=10.0, show_default=True)
@_seed_option
@_json_flag
def bench_push_cmd(task, duration, seed, as_json) -> None:
    """Energy one push of a task's user delivers to the exo, at a gait held at Ω (ground truth vs estimate)."""
    from exo_hri_bench.perf.env import push_energy
    from exo_hri_bench.validation import ConfigError

    try:
        res = push_energy(task, duration_s=duration, seed=seed)
    except ConfigError as exc:
        raise click.BadParameter(str(exc), param_hint="--duration") from None
    if _printed_json(res, as_json):
        return
    for name, r in res["runs"].items():
        click.echo(f"{name:20s} {r['pulses']} pulses: E true {r['energy_true_j']:+.1f} J "
                   f"({r['energy_true_per_pulse_j']:+.2f} J/pulse), estimated {r['energy_estimated_j']:+.1f} J; "
                   f"muscle |work| {r['muscle_abs_work_j']:.0f} J")


@bench.command("behaviour")
@_task_option("weak_muscle")
@click.option("--episodes", type=click.IntRange(1, 10_000), default=10, show_default=True)
@_seed_option
@_json_flag
def bench_behaviour_cmd(task, episodes, seed, as_json) -> None:
    """What the ACPG (E_eff = E, no learning) does on a task's test split: time to band, overshoot."""
    from exo_hri_bench.perf.env import behaviour_without_learning

    res = behaviour_without_learning(task, episodes=episodes, seed=seed)
    if _printed_json(res, as_json):
        return
    for r in res["episodes"]:
        ttb = ", ".join("never" if v is None else f"{v:.1f}" for v in r["time_to_band_s"])
        click.echo(f"seed {r['seed']}: time to band (s) {ttb}; overshoot (rad/s) "
                   f"{', '.join(f'{v:.3f}' for v in r['overshoot_rad_s'])}; band exits {r['band_exits']}; "
                   f"E est/true {r['energy_estimated_j']:.0f}/{r['energy_true_j']:.0f} J")
    click.echo(f"reached per segment {res['reached_fraction_per_segment']}; max overshoot "
               f"{res['max_overshoot_rad_s']:.3f} rad/s")


def _diagnostic_options(f):
    """--task (physics, or paper_weak / paper_strong), --episodes, --seed, --json."""
    from exo_hri_bench.perf.diagnostics import PAPER_TASKS

    for opt in reversed([
        click.option("--task", type=click.Choice(sorted(PAPER_TASKS) + _task_names()), required=True,
                     help="A physics task, or paper_weak / paper_strong (the reduced env)."),
        click.option("--episodes", type=click.IntRange(1, 1000), default=2, show_default=True,
                     help="Episodes per policy and split."),
        _seed_option, _json_flag,
    ]):
        f = opt(f)
    return f


@bench.command("intent")
@_diagnostic_options
@click.option("--window", "window_kind", type=click.Choice(["cycle", "pulse"]), default="cycle", show_default=True,
              help="One gait cycle ending at each agent step, or the user's pulses themselves.")
@click.option("--window-steps", type=click.IntRange(1, 600), default=None,
              help="Instead: windows of this many agent steps from each pulse onset.")
def bench_intent_cmd(task, episodes, seed, as_json, window_kind, window_steps) -> None:
    """Whether the agent's observed E tells the user's pushes and resistance from relaxing (ROC AUC),
    and (cycle windows) how the reward's interaction detector separates them at the task's ε_E."""
    from exo_hri_bench.perf.diagnostics import intent_observability

    window = window_steps if window_steps is not None else window_kind
    res = intent_observability(task, episodes=episodes, seed=seed, window=window)
    if _printed_json(res, as_json):
        return
    for split, r in res["splits"].items():
        if "detector" in r:
            det = r["detector"]
            click.echo(f"{task} {split} detector (ε_E {det['threshold_j']:g} J): AUC push vs relax "
                       f"{_opt(det['auc_push_vs_relax'])}, fires on {_opt(det['detection_rate']['push'], 2)} of push, "
                       f"{_opt(det['detection_rate']['resist'], 2)} of resist, {_opt(det['false_alarm_rate'], 2)} "
                       f"of relax windows; best ε_E here {_opt(det['youden_threshold_j'], 1)} J "
                       f"(Youden J {_opt(det['youden_j'], 2)})")
        w = r["windows"]
        click.echo(f"{task} {split}: AUC push vs relax {_opt(r['auc_push_vs_relax'])}, resist vs relax "
                   f"{_opt(r['auc_resist_vs_relax'])}, push vs resist {_opt(r['auc_push_vs_resist'])} "
                   f"({w['push']} push, {w['resist']} resist, {w['relax']} relax "
                   f"windows); median ΔE push {_opt(r['median_delta_e_j']['push'])} J, relax "
                   f"{_opt(r['median_delta_e_j']['relax'])} J (IQR {_opt(r['relax_delta_e_iqr_j'])}); with the true "
                   f"E: {_opt(r['auc_push_vs_relax_true_energy'])}, {_opt(r['auc_resist_vs_relax_true_energy'])}"
                   f"{_target(r['meets_target'], f'AUC push vs relax >= {INTENT_AUC_TARGET}')}")


@bench.command("alignment")
@_diagnostic_options
@click.option("--family", type=click.Choice(ALIGNMENT_FAMILIES), default="sweep", show_default=True,
              help="sweep: 27 gains and constants (chose weak_muscle's and strong_muscle's reward constants); "
                   "residual: offsets of at most ±25 J around the ACPG; heldout: 24 policies of families no "
                   "constant was chosen on; learned: TD3 checkpoints along two training runs.")
def bench_alignment_cmd(task, episodes, seed, as_json, family) -> None:
    """Whether the reward ranks a fixed family of policies as the score does (Spearman, per split)."""
    from exo_hri_bench.perf.diagnostics import reward_alignment

    res = reward_alignment(task, episodes=episodes, seed=seed, family=family)
    if _printed_json(res, as_json):
        return
    for split, r in res["splits"].items():
        click.echo(f"{task} {split} ({family}, {len(r['policies'])} policies): Spearman(return, score) "
                   f"{_opt(r['spearman'])}; best by return {r['best_by_return']} (score "
                   f"{r['score_of_best_by_return']:.1f}), best by score {r['best_by_score']} (score "
                   f"{r['best_score']:.1f}); the reward's regret {r['regret']:.1f} points"
                   f"{_target(r['meets_target'], f'Spearman >= {ALIGNMENT_SPEARMAN_TARGET}')}")


@bench.command("gap")
@_diagnostic_options
@click.option("--family", type=click.Choice(["gain", "offset"]), default="gain", show_default=True,
              help="Fixed gains E_eff = k·E, or offsets E + c.")
def bench_gap_cmd(task, episodes, seed, as_json, family) -> None:
    """How far the best single fixed rule is from each held-out user's own best rule."""
    from exo_hri_bench.perf.diagnostics import personalization_gap

    try:
        res = personalization_gap(task, episodes=episodes, seed=seed, family=family)
    except ValueError as exc:
        _fail(str(exc))
    if _printed_json(res, as_json):
        return
    for u in res["users"]:
        click.echo(f"{task} user {u['user']:>2} (strength {u['strength']:.3f}): own best {family} {u['own_best']:.3g} "
                   f"scores {u['own_best_score']:.1f}; the population's {res['population_best']:.3g} scores "
                   f"{u['population_rule_score']:.1f}; gap {u['gap']:.1f}")
    click.echo(f"{task} ({family}): the population's best rule {res['population_best']:.3g} scores "
               f"{res['population_best_score']:.1f} on average, each user's own best {res['own_best_score']:.1f}: "
               f"mean gap {res['mean_gap']:.1f} points")


def _target(met: bool | None, what: str) -> str:
    """The line's verdict on issue #17's target: met, missed, or none to judge."""
    return f" — target {what}: " + ("n/a" if met is None else "met" if met else "MISSED")


def _opt(x, digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


@bench.command("fuzz")
@click.option("--cases", type=click.IntRange(4, 10**7), default=10_000, show_default=True,
              help="Cases, spread evenly over the surfaces.")
@click.option("--surface", "surfaces", type=click.Choice(["action", "task_file", "config", "cli", "command", "packet"]),
              multiple=True,
              help="Only these surfaces (repeatable; default: all).")
@click.option("--timeout", "timeout_s", type=FiniteRange(1.0, 3600.0), default=60.0, show_default=True,
              help="Seconds a case may take before it counts as a hang.")
@_seed_option
@_json_flag
def bench_fuzz_cmd(cases, surfaces, timeout_s, seed, as_json) -> None:
    """Hostile input (actions, task files, configs, CLI arguments, whole commands on tiny configurations,
    datagrams against a live device server), each case in an isolated process: counts of ok / clear
    error and of each finding (uncaught exception, silent NaN, hang, crash, a value outside physical
    bounds accepted, an unauthenticated command applied, a session lost). Target: zero findings."""
    from exo_hri_bench.perf.fuzz import SURFACES, fuzz

    res = fuzz(cases, seed=seed, timeout_s=timeout_s, surfaces=tuple(surfaces) or SURFACES, cli_parser=parse_command)
    if _printed_json(res, as_json):
        return
    for surface, row in res["per_surface"].items():
        click.echo(f"{surface:10s} " + "  ".join(f"{k} {v}" for k, v in row.items()))
    click.echo(f"total {res['cases']} cases in {res['wall_s']:.0f} s: "
               + "  ".join(f"{k} {v}" for k, v in res["totals"].items()))
    for outcome, cases_ in res["examples"].items():
        for c in cases_:
            click.echo(f"  {outcome}: {c['surface']}: {c['case']}\n      {c['detail']}")
    from exo_hri_bench.perf.fuzz import BAD

    bad = sum(res["totals"][k] for k in BAD)
    sys.exit(1 if bad else 0)


@main.command("rollout")
@click.option("--task", type=click.Choice(_task_names()), required=True)
@click.option("--agent", default="acpg", show_default=True, help="A registered agent or module:Class.")
@click.option("--out", "out_dir", callback=_out_dir, required=True)
@_seed_option
@click.option("--split", type=click.Choice(["train", "test"]), default="test", show_default=True)
@click.option("--user", "user_index", type=click.IntRange(0, 10_000), default=None, help="Held-out cohort user index.")
@click.option("--budget", "budget_steps", type=click.IntRange(0, 10**8), default=0, show_default=True,
              help="Training steps for learning agents.")
@click.option("--action-mode", type=click.Choice(["energy", "gain", "residual"]), default="energy", show_default=True)
@click.option("--video/--no-video", default=True, show_default=True)
@click.option("--save-agent", callback=_out_dir, default=None,
              help="Also save the trained agent in this folder (for validate --agent FOLDER).")
def rollout_cmd(task, agent, out_dir, seed, split, user_index, budget_steps, action_mode, video, save_agent) -> None:
    """Run one episode and write its time series (CSV), metrics (JSON), plots and an MP4."""
    from exo_hri_bench.rollout import rollout
    from exo_hri_bench.validation import ConfigError

    click.echo(f"{agent} on {task}: training ({budget_steps} env steps on the training users), then one {split} "
               f"episode{' with video' if video else ''}", err=True)
    try:
        m = rollout(task, agent, out_dir, seed=seed, split=split, user_index=user_index,
                    budget_steps=budget_steps, action_mode=action_mode, video=video, save_agent=save_agent)
    except (ConfigError, ValueError) as exc:
        _fail(str(exc))
    ttb = ", ".join("never" if v is None else f"{v:.1f} s" for v in m["time_to_band_s"])
    click.echo(f"{task} / {agent}: time to band {ttb}; steady IAE {m['steady_iae']:.3f}; "
               f"return {m['return']:.1f}; success {m['success']}")
    click.echo(f"wrote {Path(out_dir) / 'timeseries.csv'}, metrics.json, omega.png, energy.png, joints.png"
               + (", rollout.mp4" if video else "") + (f"; the agent in {save_agent}" if save_agent else ""))


@main.command("leaderboard")
@click.option("--agents", default=None, callback=_names("agent"),
              help="Comma-separated agent names (or module:Class). Required unless --verify.")
@click.option("--tasks", default=None, callback=_names("task"), help="Comma-separated task names. Required "
              "unless --verify.")
@click.option("--seeds", type=click.IntRange(1, 1000), default=SEEDS, show_default=True,
              help="Training seeds of every agent (one seed is one training run, the unit of every interval).")
@click.option("--seed-offset", type=click.IntRange(0, 2**31 - 1000), default=0, show_default=True,
              help="The first training seed: --seeds 10 --seed-offset 100 runs seeds 100-109.")
@click.option("--seed-list", default=None, callback=seed_list_param,
              help="The training seeds themselves, comma-separated (overrides --seeds and --seed-offset).")
@click.option("--budget", "budget_steps", type=click.IntRange(0, 10**8), default=DEFAULT_BUDGET, show_default=True,
              help="Training env steps per cell (1500: the paper's 5 episodes of 30 s).")
@click.option("--budgets", callback=lambda ctx, p, v: _budgets(v), default=None,
              help="Several budgets, comma-separated (e.g. 1500,6000,30000): every cell at each, with a "
                   "sample-efficiency table and a score-vs-budget plot per task. Overrides --budget.")
@click.option("--eval-episodes", type=click.IntRange(1, 1000), default=EVAL_EPISODES, show_default=True,
              help="Test episodes per cell (cohort: every held-out user in turn, each equally often, "
                   "at least this many in all).")
@click.option("--out", "out_dir", callback=_out_dir, required=True)
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local", show_default=True)
@click.option("--workers", type=click.IntRange(1, 256), default=None, help="Parallel cells (default: 2 or CPUs).")
@click.option("--address", default=None, help="Ray cluster address (default: a local Ray instance).")
@click.option("--no-progress", is_flag=True)
@click.option("--no-plots", is_flag=True)
@click.option("--save-agents", is_flag=True,
              help="Save each trained agent in OUT/agents/<cell>/ (for validate --agent FOLDER).")
@click.option("--verify", "verify_n", type=click.IntRange(1, 10**6), default=None,
              help="Instead: recompute N cells of the board in --out, chosen at random, and compare their scores "
                   "with the stored ones (exits 1 if any differs).")
@click.option("--track", type=click.Choice(["generalization", "personalization"]), default="generalization",
              show_default=True,
              help="generalization: train on training wearers, score on held-out ones. personalization: "
                   "--agents are personalization algorithms (as `personalize`), each given --trials with every "
                   "held-out wearer of each task; --seeds, --workers, --out as here.")
@click.option("--trials", type=click.IntRange(1, 100), default=4, show_default=True,
              help="Trials with each wearer (personalization track).")
@click.option("--score-episodes", type=click.IntRange(1, 100), default=4, show_default=True,
              help="Episodes scoring each wearer's policy after each trial (personalization track).")
def leaderboard_cmd(agents, tasks, seeds, seed_offset, seed_list, budget_steps, budgets, eval_episodes, out_dir,
                    backend, workers, address, no_progress, no_plots, save_agents, verify_n, track, trials,
                    score_episodes) -> None:
    """Train every agent on every task's training users, score on held-out users, write the tables
    (or, ``--track personalization``, the personalization track over the tasks)."""
    from exo_hri_bench.leaderboard import run_leaderboard

    if verify_n is not None:
        _verify(out_dir, verify_n)
        return
    if agents is None or tasks is None:
        raise click.UsageError("--agents and --tasks are required (unless --verify)")
    if track == "personalization":
        _personalization_board(agents, tasks, seeds, trials, score_episodes, workers, out_dir)
        return

    try:
        board = run_leaderboard(agents, tasks, training_seeds(seeds, seed_offset, seed_list), out_dir,
                                budget_steps=budget_steps, backend=backend, workers=workers,
                                eval_episodes=eval_episodes, address=address, progress=not no_progress,
                                plots=not no_plots, budgets=budgets, save_agents=save_agents)
    except ValueError as exc:
        _fail(str(exc))
    for r in board["rows"]:
        score = ("failed" if r["score"] is None
                 else f"{r['score']:.1f} [{r['score_ci_low']:.1f}, {r['score_ci_high']:.1f}]")
        norm = "" if r.get("normalized") is None else f" norm. {r['normalized']:.3f}"
        above = {True: "  above probes", False: "  NOT above probes", None: ""}[r.get("above_probes")]
        click.echo(f"{r['task']:<16} {r['agent']:<16} budget {r['budget_steps']:<7} rank {r['rank'] or '-':<3} "
                   f"score {score}{norm}{above}"
                   + (" (privileged: upper bound)" if r["privileged"] else "")
                   + (f"  failed cells {r['failed_cells']}/{r['cells']}" if r["failed_cells"] else ""))
    for c in board["blind_check"].values():
        click.echo(f"BLIND BOUND {c['task']} (budget {c['budget_steps']}): best policy reading no observation "
                   f"{c['agent']} at {c['normalized']:.1%} of the oracle-random range, bound "
                   f"{board['blind_bound']:.0%}: {'met' if c['met'] else 'MISSED'}")
    click.echo(f"wrote {Path(out_dir) / 'leaderboard.md'}, leaderboard.csv, leaderboard.json, index.html")


@main.command("personalize")
@click.option("--agents", default="acpg,cmaes,bo", show_default=True, callback=_names("algorithm"),
              help="Personalization algorithms (acpg, cmaes, bo, td3_scratch, td3_ft, sac_ft, ppo_ft, or "
                   "module:Class); the population policy (fixed) and the best-in-hindsight bound are always added.")
@click.option("--task", type=click.Choice(["population", "cohort"]), default="population", show_default=True)
@click.option("--trials", type=click.IntRange(1, 100), default=4, show_default=True,
              help="Trials (episodes) with each wearer.")
@click.option("--seeds", type=click.IntRange(1, 100), default=3, show_default=True)
@click.option("--seed-offset", type=click.IntRange(0, 2**31 - 1000), default=0, show_default=True,
              help="The first seed: --seeds 3 --seed-offset 100 runs seeds 100-102.")
@click.option("--score-episodes", type=click.IntRange(1, 100), default=2, show_default=True,
              help="Fresh episodes of the wearer that score the policy after each trial.")
@click.option("--users", default=None, help="Held-out wearers' indices, comma-separated (default: all).")
@click.option("--workers", type=click.IntRange(1, 256), default=2, show_default=True)
@click.option("--pretrain-steps", type=click.IntRange(1, 10**7), default=None,
              help="Training-wearer steps that pretrain a *_ft learner (default: the leaderboard's budget).")
@click.option("--out", "out_dir", callback=_out_dir, required=True)
def personalize_cmd(agents, task, trials, seeds, seed_offset, score_episodes, users, workers, pretrain_steps,
                    out_dir) -> None:
    """The personalization track: each algorithm gets a few trials with each held-out wearer and is
    scored after each; against the population policy and each wearer's best in hindsight."""
    from exo_hri_bench.personalize.track import run_track
    from exo_hri_bench.validation import distinct_ints

    try:
        user_list = None if users is None else distinct_ints(users, 0, 999, "--users")
        report = run_track(agents, task, out_dir, trials=trials, seeds=seeds, score_episodes=score_episodes,
                           users=user_list, workers=workers, pretrain_steps=pretrain_steps,
                           seed_offset=seed_offset)
    except (ValueError, ImportError) as exc:
        _fail(str(exc))
    for name, a in report["agents"].items():
        v, lo, hi = a["score"][-1]
        sv = a["share_of_hindsight"][-1][0]
        click.echo(f"{name:<12} after {trials} trials ({a['minutes'][-1]:.1f} min): score {v:.1f} "
                   f"[{lo:.1f}, {hi:.1f}], {sv:.0%} of best in hindsight; wearers at 90 % within 4 trials: "
                   f"{a['wearers_within_target']}/{len(report['users'])}")
    g = report["grid_by_return"]
    click.echo(f"{'by return':<12} exhaustive grid search by the return: score {g['score'][0]:.1f}, "
               f"{g['share_of_hindsight']:.0%} of best in hindsight; wearers at 90 %: "
               f"{g['wearers_at_target']}/{len(report['users'])}")
    click.echo(f"wrote {Path(out_dir) / 'personalize.md'}, personalize.json, personalize.png")


def _personalization_board(agents, tasks, seeds, trials, score_episodes, workers, out_dir) -> None:
    from exo_hri_bench.personalize.track import run_board

    try:
        board = run_board(agents, tasks, out_dir, trials=trials, seeds=seeds, score_episodes=score_episodes,
                          workers=workers or 2)
    except (ValueError, ImportError) as exc:
        _fail(str(exc))
    for r in board["rows"]:
        click.echo(f"{r['task']:<12} {r['agent']:<26} score {r['score']:.1f} [{r['score_ci_low']:.1f}, "
                   f"{r['score_ci_high']:.1f}]  {r['share_of_hindsight']:.0%} of best in hindsight; wearers at 90 %: "
                   f"{r['wearers_within_target']}/{r['wearers']}")
    click.echo(f"wrote {Path(out_dir) / 'personalization.md'}, personalization.json and a folder per task")


def _verify(out_dir: str, n: int) -> None:
    from exo_hri_bench.leaderboard import verify_board

    try:
        res = verify_board(out_dir, n, progress=lambda m: click.echo(f"  {m}", err=True))
    except ValueError as exc:
        _fail(str(exc))
    for r in res["cells"]:
        detail = r.get("detail") or (f"stored mean {r['stored_mean']}, recomputed {r['recomputed_mean']}, "
                                     f"largest difference {r['max_difference']}")
        click.echo(f"{r['verdict']:<20} {r['cell']}: {detail}")
    click.echo(f"verified {res['counts']['identical']}/{res['checked']} cells identical (of {res['of']} on the board)")
    sys.exit(0 if res["verified"] else 1)


def _add_device_commands() -> None:
    """``validate``, ``device …`` and ``bench device`` (exo_hri_bench/deploy/cli.py)."""
    from exo_hri_bench.deploy.cli import bench_bridge_cmd, bench_device_cmd, bench_split_cmd, device, validate_cmd

    main.add_command(validate_cmd)
    main.add_command(device)
    bench.add_command(bench_device_cmd)
    bench.add_command(bench_split_cmd)
    bench.add_command(bench_bridge_cmd)


_add_device_commands()


def parse_command(argv: list[str]) -> click.Context:
    """Parse ``argv`` as the CLI would, down to its command, running every option's check (callbacks
    included: output folders are created), without running the command. Raises click's usage errors."""
    args = [a for a in argv]
    while args and args[0] in ("-v", "--verbose"):
        args.pop(0)
    ctx = click.Context(main, info_name="exo-hri-bench")
    cmd: click.Command = main
    name = "exo-hri-bench"
    while isinstance(cmd, click.Group):
        if not args:
            raise click.UsageError("missing command", ctx)
        name, cmd, args = cmd.resolve_command(ctx, args)
        if isinstance(cmd, click.Group):
            ctx = click.Context(cmd, info_name=name, parent=ctx)
    return cmd.make_context(name, list(args), parent=ctx)


def _printed_json(result: dict, as_json: bool) -> bool:
    """Print ``result`` as JSON when ``--json`` was given; say whether it was."""
    if as_json:
        click.echo(json.dumps(result, indent=2))
    return as_json


def _fail(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)
    sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
