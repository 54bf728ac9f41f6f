"""benchmarks.claims: intervals against scipy's own, verdicts on hand-made seeds, the duration
statistics on hand-made episodes, and (slow) the whole command at a smoke-test size."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import stats

from benchmarks.claims.intervals import difference_interval, mean_interval
from benchmarks.claims.runs import config_for, duration_stats
from benchmarks.claims.verdicts import CHANGED, FAILS, HOLDS, UNSETTLED, judge

samples = st.lists(st.floats(-100, 100, allow_nan=False, width=32), min_size=2, max_size=8)


@given(samples)
@settings(max_examples=40, deadline=None)
def test_mean_interval_is_scipys_t_interval(xs):
    iv = mean_interval(xs)
    x = np.asarray(xs, np.float64)
    if x.std(ddof=1) == 0:
        assert iv.low == pytest.approx(iv.mean) and iv.high == pytest.approx(iv.mean)
        return
    low, high = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert iv.mean == pytest.approx(x.mean()) and iv.low == pytest.approx(low) and iv.high == pytest.approx(high)


@given(samples, samples)
@settings(max_examples=40, deadline=None)
def test_difference_interval_is_welchs(xs, ys):
    x, y = np.asarray(xs, np.float64), np.asarray(ys, np.float64)
    assume(x.std(ddof=1) > 1e-3 and y.std(ddof=1) > 1e-3)  # scipy warns of cancellation below
    iv = difference_interval(xs, ys)
    ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(0.95)
    assert iv.low == pytest.approx(ci.low, rel=1e-6, abs=1e-6) and iv.high == pytest.approx(ci.high, rel=1e-6, abs=1e-6)


def test_intervals_of_one_seed_are_unsettled_and_five_seeds_use_t_4():
    assert math.isnan(mean_interval([3.0]).low) and math.isnan(difference_interval([1.0], [2.0, 3.0]).high)
    iv = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])  # sd sqrt(2.5), t(0.975, 4) = 2.7764
    assert iv.high - iv.mean == pytest.approx(2.7764451 * math.sqrt(2.5) / math.sqrt(5), rel=1e-6)
    with pytest.raises(ValueError, match="at least one value"):
        mean_interval([])
    assert mean_interval([math.nan, 1.0]).text() == "-"  # a seed that solved no task has no time per solved task


def _rows(steps, time, ret, first_minus_last=0.3, corr=0.5):
    """Hand-made per-seed rows (as the experiment table gives them), one per value."""
    return [dict(seed=i, solved_control_steps=s, solved_task_time=t, mean_control_steps=s, mean_task_time=t,
                 mean_return=r, success_rate=1.0,
                 durations=dict(first_minus_last=first_minus_last + 0.01 * i, distance_correlation=corr + 0.01 * i,
                                by_step=[0.7, 0.3, None, None]))
            for i, (s, t, r) in enumerate(zip(steps, time, ret, strict=True))]


def test_verdicts_follow_the_intervals():
    sac = _rows([4.5, 4.6, 4.4], [0.90, 0.91, 0.90], [92.0, 92.2, 91.9])
    ppo = _rows([4.6, 4.5, 4.7], [0.92, 0.91, 0.93], [88.0, 89.0, 88.5])
    seac = _rows([2.1, 2.2, 2.15], [1.00, 1.01, 0.99], [96.0, 96.5, 96.2])
    faster = _rows([3.0, 3.1, 3.05], [0.90, 0.905, 0.9], [95.0, 95.2, 95.1])
    flat = _rows([2.1, 2.2, 2.15], [1.0, 1.0, 1.0], [96.0, 96.5, 96.2], first_minus_last=-0.2, corr=-0.3)
    out = judge({"SEAC": seac, "SEAC alpha_time=4": faster}, sac, {"SAC": sac, "PPO": ppo})
    assert out["fewer_steps"]["verdict"] == HOLDS
    cut = out["fewer_steps"]["measured"]["SEAC"]["cut"]
    assert cut["mean"] == pytest.approx(1 - 2.15 / 4.5) and cut["low"] < cut["mean"] < cut["high"]
    # SEAC is 0.1 s slower: the claim fails for it, and holds for the setting that is not.
    assert out["task_time"]["verdict"] == CHANGED and out["task_time"]["passed_by"] == ["SEAC alpha_time=4"]
    assert out["return"]["verdict"] == HOLDS and out["durations"]["verdict"] == HOLDS
    bad = judge({"SEAC": flat}, sac, {"SAC": sac, "PPO": ppo})
    assert bad["task_time"]["verdict"] == FAILS and bad["durations"]["verdict"] == FAILS
    # A return within the margin below SAC's still counts as "at least".
    close = judge({"SEAC": _rows([2.1, 2.2, 2.15], [0.9] * 3, [92.0, 92.1, 91.9])}, sac, {"SAC": sac})
    assert close["return"]["verdict"] == HOLDS
    lower = judge({"SEAC": _rows([2.1, 2.2, 2.15], [0.9] * 3, [90.0, 90.1, 89.9])}, sac, {"SAC": sac})
    assert lower["return"]["verdict"] == FAILS
    one = judge({"SEAC": seac[:1]}, sac[:1], {"SAC": sac[:1]})
    assert {j["verdict"] for j in one.values()} == {UNSETTLED}


def test_duration_stats_read_long_then_short_off_episodes():
    goal = [0.5, 0.0]
    # Steps of 0.8, 0.3, 0.1 s starting 1.0, 0.4, 0.1 m from the goal; and a one-step episode.
    long_short = dict(start=[-0.5, 0.0], goal=goal, positions=[[0.1, 0.0], [0.4, 0.0], [0.5, 0.0]],
                      durations=[0.8, 0.3, 0.1])
    single = dict(start=[0.0, 0.0], goal=goal, positions=[[0.5, 0.0]], durations=[0.6])
    out = duration_stats([long_short, single])
    assert out["first_minus_last"] == pytest.approx(0.7) and out["multi_step_share"] == 0.5
    assert out["by_step"] == [pytest.approx(0.7), 0.3, 0.1, None]
    # Distances 1.0, 0.4, 0.1 and 0.5 against durations 0.8, 0.3, 0.1, 0.6: the same order.
    assert out["distance_correlation"] == pytest.approx(1.0)
    reverse = dict(long_short, durations=[0.1, 0.3, 0.8])
    assert duration_stats([reverse])["distance_correlation"] == pytest.approx(-1.0)
    assert duration_stats([reverse])["first_minus_last"] == pytest.approx(-0.7)


def test_solved_stats_leave_out_the_tasks_not_solved():
    from benchmarks.claims.runs import solved_stats
    from seac_jax.rollout import EvalMetrics

    reached = np.array([1.0, 1.0, 0.0, 1.0], np.float32)  # the third timed out: 500 steps, 100 s
    outcomes = EvalMetrics(reached_goal=reached, crashed=np.zeros(4), timed_out=1.0 - reached,
                           episode_return=np.zeros(4), control_steps=np.array([2.0, 3.0, 500.0, 4.0]),
                           task_time=np.array([0.9, 1.1, 100.0, 1.0]), energy=np.zeros(4))
    out = solved_stats(outcomes)
    assert out == {"solved_control_steps": pytest.approx(3.0), "solved_task_time": pytest.approx(1.0)}
    none = solved_stats(outcomes._replace(reached_goal=np.zeros(4)))
    assert math.isnan(none["solved_control_steps"]) and math.isnan(none["solved_task_time"])


def test_conditions_change_what_they_name_and_nothing_else():
    base = config_for("default", "seac")
    assert config_for("friction-0.6", "seac").env.friction_coefficient == 0.6
    assert config_for("goal-on-path", "sac").env.goal_on_path is True
    assert config_for("paper-preset", "seac").actor_widths == (256, 256)
    assert config_for("mass-change", "seac").env.mass_change_range == (10.0, 40.0)
    moseac = config_for("randomised-physics", "seac+moseac")
    assert moseac.adaptive_reward and moseac.env.mass_range == (10.0, 30.0)
    assert config_for("default", "seac+moseac").env == base.env and not base.adaptive_reward


def _run(condition, variant, rows, sweep=None):
    """A run's entry in claims.json, as train_and_measure writes it."""
    return {"condition": condition, "variant": variant, "config": config_for(condition, variant).to_json(),
            "seeds": [r["seed"] for r in rows], "sweep": sweep or {}, "rows": rows, "wall_s": 60.0,
            "stopped_by_budget": False}


def test_claims_page_shows_every_verdict_with_its_interval(tmp_path):
    from benchmarks.claims import judge_all, markdown

    sac = _rows([4.5, 4.6, 4.4], [0.90, 0.91, 0.90], [92.0, 92.2, 91.9])
    seac = _rows([2.1, 2.2, 2.15], [1.00, 1.01, 0.99], [96.0, 96.5, 96.2])
    faster = [dict(r, alpha_time=4.0, env_steps=100) for r in _rows([3.0, 3.1, 3.05], [0.90, 0.905, 0.9], [95.0, 95.2, 95.1])]
    runs = {"default/seac": _run("default", "seac", seac), "default/sac": _run("default", "sac", sac),
            "default/ppo": _run("default", "ppo", _rows([4.6, 4.5, 4.7], [0.92, 0.91, 0.93], [88.0, 89.0, 88.5])),
            "default/seac+moseac": _run("default", "seac+moseac", seac),
            "default/seac sweep": _run("default", "seac", faster, {"alpha_time": [4.0]}),
            "mass-change/seac": _run("mass-change", "seac", seac), "mass-change/sac": _run("mass-change", "sac", sac),
            "mass-change/seac+moseac": _run("mass-change", "seac+moseac", seac)}
    for r in runs.values():
        for row in r["rows"]:
            row.setdefault("env_steps", 100)
    data = {"settings": {"seeds": 3, "sweep_seeds": 3, "condition_seeds": 3, "budget_minutes": 15.0,
                         "argv": ["--conditions", "mass-change"]},
            "machine": {"cpu_count": 2, "machine": "x86_64", "jax_version": "0"}, "runs": runs,
            "claims": judge_all(runs, ["mass-change"]), "total_wall_s": 600.0}
    markdown.render(data, str(tmp_path))
    md = (tmp_path / "claims.md").read_text()
    cut = 100 * (1 - 2.15 / 4.5)
    assert f"{cut:.0f} [" in md  # claim 1's cut in percent, with its interval
    assert "**holds with a change** (SEAC alpha_time=4)" in md  # claim 2, passed by the sweep's setting
    assert md.count("| mass-change: ") == 1 and "| default: " in md
    assert "| default | seac alpha_time=4 | 3 |" in md and (tmp_path / "tradeoff.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "claims.json").read_text())["claims"] == json.loads(json.dumps(data["claims"]))


def _partial(runs: dict, conditions: list[str]) -> dict:
    """A partial.json as a claims run keeps it after its last finished run."""
    for r in runs.values():
        for row in r["rows"]:
            row.setdefault("env_steps", 100)
    return {"settings": {"seeds": 3, "sweep_seeds": 3, "condition_seeds": 3, "budget_minutes": 15.0,
                         "sweep": {"alpha_time": [4.0]}, "conditions": conditions, "argv": ["--resume"]},
            "machine": {"cpu_count": 2, "machine": "x86_64", "jax_version": "0"}, "runs": runs,
            "done": list(runs)[-1], "elapsed_s": 900.0}


def test_a_partial_run_is_judged_as_far_as_its_finished_runs_go(tmp_path):
    from benchmarks import claims

    sac = _rows([4.5, 4.6, 4.4], [0.90, 0.91, 0.90], [92.0, 92.2, 91.9])
    seac = _rows([2.1, 2.2, 2.15], [1.00, 1.01, 0.99], [96.0, 96.5, 96.2])
    faster = [dict(r, alpha_time=4.0) for r in _rows([3.0, 3.1, 3.05], [0.90, 0.905, 0.9], [95.0, 95.2, 95.1])]
    runs = {"default/seac": _run("default", "seac", seac), "default/sac": _run("default", "sac", sac),
            "default/ppo": _run("default", "ppo", sac), "default/seac+moseac": _run("default", "seac+moseac", seac),
            "default/seac sweep": _run("default", "seac", faster, {"alpha_time": [4.0]}),
            "mass-change/seac": _run("mass-change", "seac", seac), "mass-change/seac+moseac": _run("mass-change", "seac+moseac", seac),
            "mass-change/sac": _run("mass-change", "sac", sac), "paper-preset/seac": _run("paper-preset", "seac", seac)}
    path = tmp_path / "partial.json"
    path.write_text(json.dumps(_partial(runs, ["mass-change", "paper-preset"])))
    assert claims.main(["--from-json", str(path)]) == 0
    md = (tmp_path / "claims.md").read_text()
    assert "2 run(s) still to train (paper-preset/seac+moseac, paper-preset/sac)" in md
    assert "| mass-change: " in md and "| paper-preset: " not in md and "### paper-preset" not in md
    assert set(json.loads((tmp_path / "claims.json").read_text())["claims"]) == {"default", "mass-change"}

    del runs["default/ppo"]  # before the default physics is done there is nothing to judge
    path.write_text(json.dumps(_partial(runs, ["mass-change"])))
    with pytest.raises(SystemExit, match=r"default physics' runs are not all done \(pending: default/ppo\)"):
        claims.main(["--from-json", str(path)])


def test_a_resumed_run_keeps_the_sweep_it_started_with(tmp_path):
    from benchmarks.claims import DEFAULT_SWEEP, _parse
    from seac_jax.members import parse_sweep

    kept = {"alpha_time": [2.0, 4.0], "alpha_energy": [0.5, 1.0]}  # what an earlier default started with
    (tmp_path / "partial.json").write_text(json.dumps({"settings": {"sweep": kept}, "runs": {}, "elapsed_s": 1.0}))
    resumed = _parse(["--out", str(tmp_path), "--resume"]).sweep
    assert {k: list(v) for k, v in resumed.items()} == kept
    assert _parse(["--out", str(tmp_path)]).sweep == parse_sweep(list(DEFAULT_SWEEP))  # a fresh run: the default
    assert _parse(["--out", str(tmp_path), "--resume", "--sweep", "alpha_time=3"]).sweep == {"alpha_time": (3.0,)}
    assert _parse(["--out", str(tmp_path / "none"), "--resume"]).sweep == parse_sweep(list(DEFAULT_SWEEP))


def _finished(runs: dict) -> dict:
    """A claims.json as a finished run leaves it (three seeds, the mass-change condition)."""
    from benchmarks.claims import judge_all

    partial = _partial(runs, ["mass-change"])
    partial["settings"] |= {"tiny": False, "argv": ["--seeds", "3", "--conditions", "mass-change"]}
    return {k: v for k, v in partial.items() if k not in ("done", "elapsed_s")} | {
        "claims": judge_all(runs, ["mass-change"]), "total_wall_s": 600.0}


def test_a_rerun_trains_only_the_runs_it_names_and_keeps_the_rest(tmp_path, monkeypatch):
    from benchmarks import claims

    sac = _rows([4.5, 4.6, 4.4], [0.90, 0.91, 0.90], [92.0, 92.2, 91.9])
    seac = _rows([2.1, 2.2, 2.15], [1.00, 1.01, 0.99], [96.0, 96.5, 96.2])
    old_ppo = _rows([4.6, 4.5, 4.7], [0.92, 0.91, 0.93], [88.0, 88.2, 88.4])
    runs = {"default/seac": _run("default", "seac", seac), "default/sac": _run("default", "sac", sac),
            "default/ppo": _run("default", "ppo", old_ppo), "default/seac+moseac": _run("default", "seac+moseac", seac),
            "default/seac sweep": _run("default", "seac", [dict(r, alpha_time=4.0) for r in seac], {"alpha_time": [4.0]}),
            "mass-change/seac": _run("mass-change", "seac", seac),
            "mass-change/seac+moseac": _run("mass-change", "seac+moseac", seac),
            "mass-change/sac": _run("mass-change", "sac", sac)}
    out = tmp_path / "claims"
    out.mkdir()
    first = json.loads(json.dumps(_finished(runs)))
    (out / "claims.json").write_text(json.dumps(first))
    # The budget may differ from the first command's (15 min): a wall-clock cap, each run records its own.
    # The conditions are not given: a rerun and its resumption take the finished run's (mass-change only).
    flags = ["--out", str(out), "--seeds", "3", "--sweep-seeds", "3", "--condition-seeds", "3", "--budget-minutes", "50"]
    trained, kill_in = [], {"default/ppo"}

    def train(condition, variant, seeds, budget_s, out_dir, say, sweep=None, episodes=0, **overrides):
        assert budget_s == 50 * 60
        trained.append(f"{condition}/{variant}")
        if trained[-1] in kill_in:
            kill_in.remove(trained[-1])
            raise KeyboardInterrupt  # killed while it trains this run
        rows = _rows([4.4, 4.5, 4.6], [0.90, 0.90, 0.91], [91.4, 91.5, 91.6]) if variant == "ppo" else sac
        for row in rows:
            row["env_steps"] = 100
        return _run(condition, variant, rows) | {"wall_s": 100.0, "budget_s": budget_s}

    monkeypatch.setattr(claims, "train_and_measure", train)
    with pytest.raises(KeyboardInterrupt):  # killed in the first run it trains again: nothing of it is lost
        claims.main([*flags, "--rerun", "default/ppo", "mass-change/sac"])
    assert trained == ["default/ppo"] and json.loads((out / "claims.json").read_text()) == first
    kill_in.add("mass-change/sac")
    with pytest.raises(KeyboardInterrupt):  # resumed, and killed again in its second run
        claims.main([*flags, "--resume"])
    with pytest.raises(SystemExit, match="seeds: 3 -> 5"):  # the rerun's flags must be the first command's
        claims.main([*flags, "--seeds", "5", "--resume"])
    assert claims.main([*flags, "--resume"]) == 0  # goes on: only the run it had not finished
    assert trained == ["default/ppo", "default/ppo", "mass-change/sac", "mass-change/sac"]

    data = json.loads((out / "claims.json").read_text())
    assert list(data["runs"]) == list(runs)  # same runs, same order
    assert all(data["runs"][k] == first["runs"][k] for k in runs if k not in ("default/ppo", "mass-change/sac"))
    assert [r["mean_return"] for r in data["runs"]["default/ppo"]["rows"]] == [91.4, 91.5, 91.6]
    assert data["claims"]["default"]["return"] != first["claims"]["default"]["return"]  # judged on the new PPO
    assert set(data["claims"]) == {"default", "mass-change"} and data["machine"] == first["machine"]
    assert data["settings"]["argv"] == first["settings"]["argv"] and data["settings"]["budget_minutes"] == 15.0
    assert [r["runs"] for r in data["reruns"]] == [["default/ppo", "mass-change/sac"]]
    # The replaced runs' 2 x 60 s are out; the time spent since (the fake runs take none) is in.
    assert 600.0 - 2 * 60.0 <= data["total_wall_s"] < 600.0 - 2 * 60.0 + 30.0
    md = (out / "claims.md").read_text()
    assert "Made by `python -m benchmarks.claims --seeds 3 --conditions mass-change` in " in md
    assert "(the reruns below included) on\n2 CPU cores (x86_64, jax 0)" in md  # the first command's machine
    assert "--rerun default/ppo mass-change/sac` trained default/ppo, mass-change/sac again" in md
    assert "budget 50 min a run); the runs it did not name were kept as they were" in md
    assert "| default | ppo | 3 |" in md and "| 100 s (budget of 50 min) |" in md
    assert not (out / "partial.json").exists()

    with pytest.raises(SystemExit) as exit_:  # a finished run has nothing to resume: refused, not trained again
        claims.main([*flags, "--resume"])
    assert exit_.value.code == 2 and len(trained) == 4
    with pytest.raises(SystemExit, match=r"conditions: \['mass-change'\] -> \['friction-0.6'\]"):
        claims.main([*flags, "--rerun", "default/ppo", "--conditions", "friction-0.6"])
    assert claims.main([*flags, "--rerun", "default/ppo", "default/ppo"]) == 0  # named twice, trained once
    data = json.loads((out / "claims.json").read_text())
    assert trained[4:] == ["default/ppo"] and data["reruns"][-1]["runs"] == ["default/ppo"]


@pytest.mark.parametrize("extra, named", [
    (["--rerun", "default/dqn"], "claims.json; its runs: ['default/ppo']"),
    (["--rerun", "default/ppo", "--resume"], "--rerun starts from --out's finished claims.json"),
    (["--rerun", "default/ppo", "--from-json", "x.json"], "--rerun starts from --out's finished claims.json"),
])
def test_a_bad_rerun_is_refused_naming_what_is_allowed(extra, named, tmp_path, capsys):
    from benchmarks import claims

    out = tmp_path / "claims"
    with pytest.raises(SystemExit) as exit_:
        claims.main(["--out", str(out), "--rerun", "default/ppo"])
    assert exit_.value.code == 2 and "is not a file" in capsys.readouterr().err  # nothing finished to rerun
    with pytest.raises(SystemExit) as exit_:
        claims.main(["--rerun", "default/ppo"])
    assert exit_.value.code == 2 and "--rerun needs --out naming the folder" in capsys.readouterr().err
    out.mkdir()
    runs = {"default/ppo": _run("default", "ppo", _rows([4.6], [0.9], [88.0]))}
    (out / "claims.json").write_text(json.dumps({"settings": {}, "runs": runs}))
    with pytest.raises(SystemExit) as exit_:
        claims.main(["--out", str(out), *extra])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and named in err, err


@pytest.mark.parametrize("argv, named", [
    (["--seeds", "0"], "--seeds=0 must be >= 1"),
    (["--condition-seeds", "-1"], "--condition-seeds=-1 must be >= 1"),
    (["--budget-minutes", "0"], "--budget-minutes=0.0 must be > 0"),
    (["--conditions", "friction", "mass-change"], "--conditions ['friction'] unknown; allowed: ['friction-0.6'"),
    (["--conditions", "default"], "--conditions ['default'] unknown"),
    (["--sweep", "alpha_time"], "must look like FIELD=V1,V2"),
    (["--sweep", "alpha_time=fast"], "'fast' is not a number"),
    (["--sweep", "alpha_speed=1,2"], "cannot sweep 'alpha_speed'"),
])
def test_bad_flags_are_refused_naming_the_value_and_what_is_allowed(argv, named, capsys, tmp_path):
    from benchmarks import claims

    with pytest.raises(SystemExit) as exit_:
        claims.main([*argv, "--out", str(tmp_path / "out")])
    assert exit_.value.code == 2 and named in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # refused before anything was made


@pytest.mark.slow
def test_claims_command_judges_every_claim_and_redraws_from_json(tmp_path, monkeypatch):
    from benchmarks import claims
    from benchmarks.claims import runs as claim_runs

    out = tmp_path / "claims"
    # One seed: the same programs as the tiny report's (tests/test_report.py), which then loads
    # them from the session's compilation cache; verdicts from intervals are tested above.
    args = ["--tiny", "--seeds", "1", "--sweep-seeds", "1", "--condition-seeds", "1", "--sweep", "alpha_time=3",
            "--conditions", "friction-0.6", "--out", str(out)]
    assert claims.main(args) == 0
    data = json.loads((out / "claims.json").read_text())
    assert sorted(data["runs"]) == sorted(["default/seac", "default/sac", "default/ppo", "default/seac+moseac",
                                           "default/seac sweep", "friction-0.6/seac", "friction-0.6/seac+moseac",
                                           "friction-0.6/sac"])
    for condition in ("default", "friction-0.6"):
        assert {j["verdict"] for j in data["claims"][condition].values()} == {UNSETTLED}, condition
    assert set(data["claims"]["default"]["task_time"]["measured"]) == {"SEAC", "SEAC+MOSEAC", "SEAC alpha_time=3"}
    for name, run in data["runs"].items():
        assert len(run["rows"]) == 1 and all(math.isfinite(r["mean_return"]) for r in run["rows"]), name
        assert all("durations" in r for r in run["rows"]) == name.split("/")[1].startswith("seac"), name
        assert all("solved_task_time" in r and "solved_control_steps" in r for r in run["rows"]), name
    assert len(list((out / "policies").glob("*/policies/*.npz"))) == len(data["runs"])  # every run's, SAC's too
    assert data["runs"]["friction-0.6/sac"]["config"]["env"]["friction_coefficient"] == 0.6
    md = (out / "claims.md").read_text()
    assert "## Where the claims break" in md and "friction-0.6" in md and (out / "tradeoff.png").stat().st_size > 10_000
    assert not (out / "partial.json").exists()
    redrawn = tmp_path / "redrawn"
    assert claims.main(["--from-json", str(out / "claims.json"), "--out", str(redrawn)]) == 0
    assert (redrawn / "claims.md").read_text() == md

    # A killed run goes on from its finished runs: nothing trains again, other flags are refused.
    (out / "partial.json").write_text(json.dumps({**data, "done": "friction-0.6/sac", "elapsed_s": 10.0}))
    monkeypatch.setattr(claim_runs, "train_and_measure", lambda *a, **k: pytest.fail("a finished run trained again"))
    monkeypatch.setattr(claims, "train_and_measure", lambda *a, **k: pytest.fail("a finished run trained again"))
    with pytest.raises(SystemExit, match="seeds: 1 -> 3"):
        claims.main([*args, "--seeds", "3", "--resume"])
    assert claims.main([*args, "--resume"]) == 0
    assert json.loads((out / "claims.json").read_text())["claims"] == data["claims"]


def test_report_refuses_a_claims_file_that_is_not_there_before_it_trains(tmp_path, capsys):
    from benchmarks import report

    with pytest.raises(SystemExit) as exit_:
        report.main(["--tiny", "--claims", str(tmp_path / "missing.json"), "--out", str(tmp_path / "out")])
    assert exit_.value.code == 2 and "missing.json' is not a file" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_report_shows_the_claims_verdicts_and_names_their_reruns(tmp_path):
    from benchmarks import report
    from benchmarks.claims.runs import run_name

    sac = _rows([4.5, 4.6, 4.4], [0.90, 0.91, 0.90], [92.0, 92.2, 91.9])
    seac = _rows([2.1, 2.2, 2.15], [1.00, 1.01, 0.99], [96.0, 96.5, 96.2])
    runs = {run_name(c, v): _run(c, v, sac if v in ("sac", "ppo") else seac)
            for c in ("default", "mass-change") for v in ("seac", "sac", "ppo", "seac+moseac")
            if c == "default" or v != "ppo"}
    runs["default/seac sweep"] = _run("default", "seac", [dict(r, alpha_time=4.0) for r in seac], {"alpha_time": [4.0]})
    finished = _finished(runs) | {"reruns": [{"runs": ["default/ppo"], "date": "2026-12-24",
                                              "code": {"commit": "abcdef0123", "changed": False}}]}
    path = tmp_path / "claims.json"
    path.write_text(json.dumps(finished))
    example = str(Path(__file__).resolve().parents[1] / "reports" / "2026-12-22-cpu2" / "report.json")
    assert report.main(["--from-json", example, "--out", str(tmp_path / "report"), "--claims", str(path)]) == 0
    md = (tmp_path / "report" / "report.md").read_text()
    section = md[md.index("## The paper's claims, tested with seeds"):]
    assert "claims.json` (3 seeds per algorithm" in section
    assert "Trained again: default/ppo on 2026-12-24 (commit abcdef0)." in section
    assert "| 1. SEAC needs fewer control steps than SAC at 5 Hz |" in section and "| mass-change: " in section
