"""The race to a success level (benchmarks.race): how it reads curves, the fresh process it
runs each trainer in, and the code version its result names."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from benchmarks import race
from benchmarks.fresh_process import call_in_fresh_process
from benchmarks.results_io import code_version


def _curve(steps, success):
    return [{"env_steps": s, "wall_time": 10.0 + i, "success_rate": r} for i, (s, r) in enumerate(zip(steps, success))]


def test_the_spacing_of_evaluations_leaves_out_the_one_before_training():
    # Brax evaluates once at step 0, then every 229 376 steps; ours is set to that spacing.
    brax = _curve([0, 229_376, 458_752, 688_128, 917_504], [0.0, 0.1, 0.5, 0.9, 0.96])
    assert race.eval_spacing(brax) == 229_376
    assert race.eval_spacing(_curve([112_640, 215_040], [0.2, 0.3])) == 102_400
    assert race.eval_spacing(_curve([0, 4096], [0.0, 0.0])) is None  # one training evaluation: no spacing


def test_an_outcome_is_the_first_evaluation_at_or_above_the_level():
    curve = _curve([0, 229_376, 458_752, 688_128], [0.0, 0.94, 0.95, 0.97])
    assert race.outcome(curve, 0.95) == {"time_to_level": 12.0, "steps_to_level": 458_752, "first_eval_s": 11.0,
                                         "evaluations": 4, "last_success": 0.97}
    # A float32 mean of 950 successes in 1 000 (0.949999988) is 95%.
    assert race.outcome(_curve([229_376, 458_752], [0.5, float(np.float32(950) / np.float32(1000))]), 0.95)[
        "steps_to_level"] == 458_752
    # Brax's evaluation before any training does not count (ours makes none).
    assert race.outcome(_curve([0, 229_376], [0.96, 0.5]), 0.95)["time_to_level"] is None
    never = race.outcome(curve, 0.99)
    assert never["time_to_level"] is None and never["steps_to_level"] is None and never["last_success"] == 0.97


def test_a_fresh_process_returns_the_functions_result_and_names_a_failed_call():
    from seac_jax.compilation_cache import host_cpu

    assert call_in_fresh_process("seac_jax.compilation_cache", "host_cpu") == host_cpu()
    with pytest.raises(RuntimeError, match=re.escape("seac_jax.compilation_cache.no_such_function() failed")):
        call_in_fresh_process("seac_jax.compilation_cache", "no_such_function")


def test_a_result_names_the_commit_it_was_measured_on():
    version = code_version()
    if version["commit"] is None:
        pytest.skip("not a git checkout: a result made here names no commit")
    assert re.fullmatch(r"[0-9a-f]{40}", version["commit"]) and isinstance(version["changed"], bool)


@pytest.mark.parametrize("argv, message", [(["--level", "0"], "--level=0.0 must be a success rate in"),
                                           (["--level", "1.5"], "--level=1.5 must be a success rate in"),
                                           (["--budget-minutes", "0"], "--budget-minutes=0.0 must be > 0"),
                                           (["--budget-minutes", "inf"], "--budget-minutes=inf must be > 0 and finite")])
def test_bad_race_flags_are_refused_naming_the_value(argv, message, capsys):
    with pytest.raises(SystemExit):
        race.main(argv)
    assert message in capsys.readouterr().err


def test_a_race_with_keep_replaces_the_rows_it_runs_and_keeps_the_others_with_their_commit(tmp_path, monkeypatch, capsys):
    out = tmp_path / "race.json"
    earlier = {"level": 0.95, "budget_s": 300.0, "tiny": False, "code": {"commit": "a" * 40, "changed": False},
               "rows": [{"algo": algo, "seed": seed, "old": True} for algo in ("seac", "ppo") for seed in (0, 1)]}
    out.write_text(json.dumps(earlier))
    leg = {"time_to_level": 1.0}
    monkeypatch.setattr(race, "race", lambda algo, seed, *args: {"algo": algo, "seed": seed, "old": False,
                                                                  **{name: leg for name in race.LEGS}})
    monkeypatch.setattr(race, "code_version", lambda: {"commit": "b" * 40, "changed": False})
    written = race.main(["--algos", "ppo", "eppo", "--seeds", "1", "--keep", "--out", str(out)])
    assert [(r["algo"], r["seed"], r["old"], r["code"]["commit"][0]) for r in written["rows"]] == [
        ("seac", 0, True, "a"), ("seac", 1, True, "a"), ("eppo", 1, False, "b"), ("ppo", 0, True, "a"),
        ("ppo", 1, False, "b")]
    assert json.loads(out.read_text())["rows"] == written["rows"]
    # Another level than the kept rows' is refused before anything races, naming both values.
    with pytest.raises(SystemExit):
        race.main(["--algos", "ppo", "--level", "0.9", "--keep", "--out", str(out)])
    assert "level: 0.95 (in" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        race.main(["--keep", "--out", str(tmp_path / "none.json")])
    assert "--keep needs --out naming an earlier race's result" in capsys.readouterr().err
