"""python -m benchmarks.report end to end on a tiny budget: every figure and table entry is
produced and finite, and --from-json redraws the same report without training."""

from __future__ import annotations

import json
import math
import re

import pytest

from benchmarks import peers, report
from benchmarks.report import collect, labels, tables
from benchmarks.smoke import tiny_training
from tests.doc_tables import example_report

# The longest test of the suite (every trainer compiles once, the benchmarks run): run by
# .ci/run's slow pass beside one other worker (its stages use about one core each; its
# benchmark subprocesses only measure positive finite rates here). It covers the benchmark
# scripts and Brax's trainers too.
pytestmark = pytest.mark.slow

FIGURES = ("return.png", "task_time.png", "control_rate.png", "control_steps.png", "results_table.png")


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert report.main(["--tiny", "--seeds", "1", "--out", str(out)]) == 0
    return out


def _tables(markdown: str) -> list[list[list[str]]]:
    """Every markdown table as rows of cells (header and separator rows dropped)."""
    tables, current = [], []
    for line in markdown.splitlines() + [""]:
        if line.startswith("|"):
            current.append([c.strip() for c in line.strip("|").split("|")])
        elif current:
            tables.append([row for row in current[2:]])
            current = []
    return tables


def test_every_figure_is_written_and_shown(tiny_report):
    markdown = (tiny_report / "report.md").read_text()
    for name in FIGURES:
        data = (tiny_report / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
        assert f"]({name})" in markdown, name


def test_every_table_entry_is_produced_and_finite(tiny_report):
    data = json.loads((tiny_report / "report.json").read_text())
    rows = tables.main_table(data)
    assert [r["algo"] for r in rows] == list(labels.ALGOS)
    for row in rows:
        for key, value in row.items():
            if key.startswith("paper") or key == "algo":
                continue
            assert isinstance(value, (int, float)) and math.isfinite(value), (row["algo"], key, value)
    few, many = labels.task_counts(data)
    assert (few, many) == (16, 16)  # a tiny run evaluates on as many tasks as it trains with
    for run in data["algorithms"].values():
        assert len(run["tasks100"]["control_steps"][0]) == few and run["eval1000"][0]["episodes"] == many
    for name, peer in data["peers"].items():
        assert peer["curve"] and peer["env_steps_per_s"] > 0 and peer["updates_per_s"] > 0, name
    assert data["python_loop"]["env_steps_per_s"] > 0 and data["python_loop"]["updates_per_s"] > 0
    assert data["throughput"]["env"]["rows"] and data["throughput"]["train"]["rows"]
    scale = data["throughput"]["scale"]["rows"]
    assert [(r["algo"], r["devices"]) for r in scale] == [("seac", 1), ("seac", 2)]  # the --tiny layouts
    assert all(r["env_steps_per_s"] > 0 and r["updates_per_s"] > 0 for r in scale) and scale[0]["env_steps_ratio"] == 1.0

    drawn = _tables((tiny_report / "report.md").read_text())
    # results, time to solve, the race, peers, env throughput, train throughput, scale
    assert len(drawn) == 7, [len(t) for t in drawn]
    results, time_to_solve, race_rows, peer_rows, env_rows, train_rows, scale_rows = drawn
    assert [row[0] for row in race_rows] == [labels.LABELS["ppo"]] and all(len(r) == 10 for r in race_rows)
    assert len(scale_rows) == len(scale) and all(len(r) == 8 for r in scale_rows)
    assert len(results) == 14 and all(len(r) == 5 for r in results)
    assert len(time_to_solve) == 4 + len(peers.TINY_VARIANTS) and len(peer_rows) == len(peers.TINY_VARIANTS) + 1
    for table in drawn:
        for row in table:
            for cell in row:
                assert cell and not re.search(r"\bnan\b|\binf\b", cell, re.I), row
    # Measured entries (not "never reached" times, not the paper's blanks) are numbers.
    for row in results:
        for cell in row[1:]:
            assert re.match(r"^-?[\d,.]+(e[+-]\d+)?", cell), row
    for row in env_rows + train_rows:
        assert all(cell != "-" for cell in row[:3]), row


def test_the_readme_summary_quotes_the_reports_own_cells(tiny_report):
    # The README's headline table (tests/doc_tables.py) is made from report.json: its cells
    # are the report's own results, time-to-solve and peer cells, per algorithm, and each
    # Brax trainer's time lands in the column of the algorithm it is compared with.
    data = json.loads((tiny_report / "report.json").read_text())
    summary = _tables(tables.summary_table(data))[0]
    drawn = _tables((tiny_report / "report.md").read_text())
    results, time_to_solve = drawn[:2]
    peer_rows = next(t for t in drawn if any(row[0].startswith("brax") and len(row) == 11 for row in t))
    columns = {labels.LABELS[algo]: 1 + i for i, algo in enumerate(labels.ALGOS)}
    assert len(summary) == 7 and all(len(r) == 1 + len(columns) for r in summary)
    for column in columns.values():
        assert summary[0][column] == f"{results[0][column]} / {results[1][column]}"  # success / crash
        assert summary[6][column] == results[13][column]  # training wall time
        assert summary[4][column] == time_to_solve[column - 1][2]  # ours, to 95%
    brax = {row[1]: row[8] for row in peer_rows if row[0].startswith("brax")}  # vs ours -> peer to 95%
    assert len(brax) == len(peers.TINY_VARIANTS)
    # With a race (the report's own stage), the Brax row is the race's: ours from a cold start / Brax's.
    race = {row[0]: f"{row[5]} / {row[4]}" for row in drawn[2]}
    assert {label: summary[5][column] for label, column in columns.items()} == {label: race.get(label, "- / -") for label in columns}
    without_race = _tables(tables.summary_table({k: v for k, v in data.items() if k != "race"}))[0]
    assert {label: without_race[5][column] for label, column in columns.items()} == {label: brax.get(label, "-") for label in columns}


def test_the_race_stops_each_run_at_its_first_evaluation_at_the_level(tiny_report):
    # The tiny race (PPO at the smoke size, level 5%): Brax's trainer, ours from an empty
    # compilation cache and ours again with the cache that run filled, each in a fresh process.
    race = json.loads((tiny_report / "report.json").read_text())["race"]
    (row,) = race["rows"]
    assert row["algo"] == "ppo" and race["level"] == 0.05 and set(row["curves"]) == {"brax", "ours_cold", "ours_warm"}
    for leg, curve in row["curves"].items():
        reached = [i for i, point in enumerate(curve) if point["success_rate"] >= race["level"]]
        assert curve and (not reached or reached[0] == len(curve) - 1), (leg, curve)
        assert row[leg]["steps_to_level"] == (curve[-1]["env_steps"] if reached else None), leg
    # Ours reaches 5% (one task in 16) before its last planned step, so the stop at the level ran.
    assert row["ours_cold"]["steps_to_level"] is not None
    assert row["curves"]["ours_cold"][-1]["env_steps"] < tiny_training("ppo")["total_steps"]
    # The warm run trains as the cold one did (the same programs, loaded instead of compiled).
    assert [p["success_rate"] for p in row["curves"]["ours_warm"]] == [p["success_rate"] for p in row["curves"]["ours_cold"]]
    assert row["ours_warm"]["first_eval_s"] < row["ours_cold"]["first_eval_s"]


def test_the_benchmarks_and_peers_write_complete_finite_rows(tiny_report):
    # The report's throughput stage runs the two benchmark scripts (the env one in a fresh
    # process, one JAX device per core) and its peers stage Brax's own SAC and PPO
    # trainers (one env each, a tiny run) through the Brax API.
    data = json.loads((tiny_report / "report.json").read_text())
    env = data["throughput"]["env"]
    assert [row["num_envs"] for row in env["rows"]] == [32]
    for row in env["rows"]:
        for key in ("exact_steps_per_s", "exact_one_device_steps_per_s", "batch_one_device_steps_per_s",
                    "vmap_over_batch", "minimal_jax_steps_per_s", "minimal_numpy_steps_per_s", "exact_over_numpy"):
            assert math.isfinite(row[key]) and row[key] > 0, (row["num_envs"], key)
        assert row["devices"] == env["num_devices"] >= 1  # 32 envs split evenly
    assert env["cpu_count"] >= 1 and env["jax_version"]
    train = {row["algo"]: row for row in data["throughput"]["train"]["rows"]}
    assert train["sac"]["updates_per_s"] > 0 and math.isfinite(train["sac"]["flops_per_update"])
    assert train["sac"]["flops_per_update"] > 0 and 0 < train["sac"]["share_of_matmul_rate"]
    assert train["eppo"]["env_steps_per_s"] > 0
    assert sorted(data["peers"]) == sorted(peers.run_name(*variant) for variant in peers.TINY_VARIANTS)
    for name, peer in data["peers"].items():
        assert all(math.isfinite(point["mean_return"]) for point in peer["curve"]), name


def test_the_time_to_solve_table_counts_each_runs_programs_where_the_report_recorded_them(tiny_report):
    data = json.loads((tiny_report / "report.json").read_text())
    runs = [*data["algorithms"].values(), *data["peers"].values()]
    for run in runs:  # how many depends on what this process and the cache held (test_compilation_cache)
        use = run["compilation"]
        assert all(isinstance(use[k], int) and use[k] >= 0 for k in ("loaded", "compiled", "written")), use
        assert use["written"] <= use["compiled"], use
    rows = _tables(tables.time_to_table(data))[0]
    assert len(rows) == len(runs)
    assert [row[-1] for row in rows] == [f"{r['compilation']['loaded']} / {r['compilation']['compiled']}" for r in runs]
    # A report made before the count existed is drawn as before: no column of dashes.
    older = {**data, **{part: {name: {k: v for k, v in run.items() if k != "compilation"}
                               for name, run in data[part].items()} for part in ("algorithms", "peers")}}
    assert [len(row) for row in _tables(tables.time_to_table(older))[0]] == [len(row) - 1 for row in rows]


def test_from_json_redraws_the_same_report(tiny_report, tmp_path):
    assert report.main(["--from-json", str(tiny_report / "report.json"), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "report.md").read_text() == (tiny_report / "report.md").read_text()
    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 10_000


def test_resume_goes_on_from_the_finished_stages(tiny_report, tmp_path, monkeypatch):
    data = json.loads((tiny_report / "report.json").read_text())
    done = {k: data[k] for k in ("settings", "machine", "paper", "algorithms", "peers")}
    (tmp_path / "partial.json").write_text(json.dumps({**done, "done": "peers", "elapsed_s": 100.0}))

    def must_not_run(*args, **kwargs):
        raise AssertionError("a finished stage ran again")

    monkeypatch.setattr(collect, "run_algorithm", must_not_run)
    monkeypatch.setattr(collect.peers, "brax_trainers", must_not_run)
    # The stages after "peers" run again; the killed run's own results stand in for them
    # here (the fixture's run covers them).
    rerun = []
    monkeypatch.setattr(collect.peers, "python_loop", lambda **kw: rerun.append("python_loop") or data["python_loop"])
    monkeypatch.setattr(collect, "run_race", lambda tiny, budget: rerun.append("race") or data["race"])
    monkeypatch.setattr(collect, "run_throughput", lambda tiny: rerun.append("throughput") or data["throughput"])
    # Other flags than the killed run's are refused, naming what changed; nothing is lost.
    with pytest.raises(SystemExit, match="seeds: \\[0\\] -> \\[0, 1\\]"):
        report.main(["--tiny", "--seeds", "2", "--out", str(tmp_path), "--resume"])
    assert (tmp_path / "partial.json").exists()
    assert report.main(["--tiny", "--seeds", "1", "--out", str(tmp_path), "--resume"]) == 0
    resumed = json.loads((tmp_path / "report.json").read_text())
    assert resumed["algorithms"] == data["algorithms"] and resumed["peers"] == data["peers"]
    assert resumed["total_wall_s"] > 100.0 and resumed["settings"]["resumed_after"] == "peers"
    assert "resumed after the stage 'peers'" in (tmp_path / "report.md").read_text()
    assert not (tmp_path / "partial.json").exists()
    assert rerun == ["race", "python_loop", "throughput"]


def test_a_rerun_trains_only_the_algorithms_it_names_and_keeps_the_rest(tiny_report, tmp_path, monkeypatch):
    data = json.loads((tiny_report / "report.json").read_text())
    data["claims"] = example_report()["claims"]  # a claims section (--claims) stays unless replaced
    (tmp_path / "report.json").write_text(json.dumps(data))
    trained = []

    def retrained(algo, seeds, budget_s, out_dir, tiny, say):
        trained.append(algo)
        if algo == "ppo" and trained.count("ppo") == 1:
            raise KeyboardInterrupt  # the first rerun is killed in its second algorithm
        return data["algorithms"][algo] | {"train_wall_s": 1.0, "retrained": True}

    def must_not_run(*args, **kwargs):
        raise AssertionError("a kept stage ran again")

    ran_beside = []

    def brax_again(kind, elastic, *args, **kwargs):  # Brax's trainer beside a rerun algorithm
        ran_beside.append(peers.run_name(kind, elastic))
        return data["peers"][peers.run_name(kind, elastic)] | {"wall_s": 2.0, "retrained": True}

    monkeypatch.setattr(collect, "run_algorithm", retrained)
    monkeypatch.setattr(collect.peers, "brax_run", brax_again)
    monkeypatch.setattr(collect.peers, "python_loop", must_not_run)
    monkeypatch.setattr(collect, "run_race", must_not_run)
    monkeypatch.setattr(collect, "run_throughput", must_not_run)
    with pytest.raises(SystemExit, match="seeds: \\[0\\] -> \\[0, 1\\]"):  # the finished run's settings, or nothing
        report.main(["--tiny", "--seeds", "2", "--out", str(tmp_path), "--rerun", "ppo"])
    with pytest.raises(KeyboardInterrupt):
        report.main(["--tiny", "--seeds", "1", "--budget-minutes", "30", "--out", str(tmp_path), "--rerun", "ppo", "eppo", "ppo"])
    assert json.loads((tmp_path / "report.json").read_text()) == data  # a killed rerun loses nothing
    race = tmp_path / "race.json"
    race.write_text(json.dumps(data["race"] | {"level": 0.5}))
    assert report.main(["--tiny", "--seeds", "1", "--out", str(tmp_path), "--resume", "--race", str(race)]) == 0
    assert trained == ["eppo", "ppo", "ppo"]  # elastic PPO, done before the kill, is not trained again
    redone = json.loads((tmp_path / "report.json").read_text())
    assert list(redone["algorithms"]) == list(data["algorithms"])
    for algo, r in redone["algorithms"].items():
        assert r.get("retrained", False) == (algo in ("eppo", "ppo"))
    assert {k: redone[k] for k in ("python_loop", "throughput")} == {k: data[k] for k in ("python_loop", "throughput")}
    # Brax's PPO at 5 Hz takes PPO's preset: it ran again, once (after the kill), and only it.
    assert ran_beside == ["brax_ppo_5hz"] and list(redone["peers"]) == list(data["peers"])
    for name, r in redone["peers"].items():
        assert r == (data["peers"][name] | {"wall_s": 2.0, "retrained": True} if name == "brax_ppo_5hz" else data["peers"][name])
    assert redone["race"]["level"] == 0.5  # --race replaced the kept race
    assert redone["claims"] == data["claims"]
    assert redone["settings"]["argv"] == data["settings"]["argv"] and redone["machine"] == data["machine"]
    (rerun,) = redone["reruns"]
    assert rerun["runs"] == ["ppo", "eppo"] and rerun["budget_minutes"] == 30 and rerun["peers"] == ["brax_ppo_5hz"]
    replaced = sum(data["algorithms"][a]["train_wall_s"] for a in ("eppo", "ppo")) + data["peers"]["brax_ppo_5hz"]["wall_s"]
    assert redone["total_wall_s"] > data["total_wall_s"] - replaced
    page = (tmp_path / "report.md").read_text()
    assert "ran again with them, as they take our presets' settings: brax ppo 5hz." in page
    assert "trained PPO (5 Hz), elastic PPO again" in page and "## The paper's claims, tested with seeds" in page
    assert "(resumed after the stage 'eppo' of a killed run; the time counts both parts; the reruns below included)" in page
    assert not (tmp_path / "partial.json").exists()


@pytest.mark.parametrize("argv, message", [
    (["--rerun", "dqn"], "argument --rerun: invalid choice: 'dqn'"),
    (["--rerun", "ppo", "--resume"], "--rerun starts from --out's finished report.json"),
    (["--rerun", "ppo"], "is not a file"),
])
def test_a_bad_report_rerun_is_refused_naming_what_is_allowed(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        report.main(["--out", str(tmp_path), *argv])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_resume_of_a_finished_report_is_refused_not_trained_again(tmp_path, capsys):
    (tmp_path / "report.json").write_text("{}")
    with pytest.raises(SystemExit) as exit_:
        report.main(["--out", str(tmp_path), "--resume"])
    assert exit_.value.code == 2
    assert "holds a finished report.json and no partial.json: nothing to resume" in capsys.readouterr().err

