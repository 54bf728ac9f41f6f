"""seac_jax.plot on hand-built histories, traces and tables: every figure is drawn and not
blank, bands only with several seeds, the trade-off's points are the seeds' means, bad input
is named; the report's five figures come out of it; matplotlib stays optional."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")  # the tests only save files

import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from seac_jax import plot  # noqa: E402
from seac_jax.plot import canvas  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def assert_drawn(fig, path) -> None:
    """The figure saved as a PNG has many coloured pixels and more than a few colours."""
    fig.savefig(path, dpi=60)
    image = mpimg.imread(path)[..., :3]
    not_white = (image < 0.95).any(axis=-1).mean()
    colours = np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0).shape[0]
    assert not_white > 0.005 and colours > 8, (not_white, colours)


def history(seeds: int | None, points: int = 6) -> list[dict]:
    """metrics.jsonl lines as ``loop.train`` logs them (per-seed lists when ``seeds``)."""
    lines = []
    for k in range(points):
        shifts = np.arange(seeds or 1) * 0.05
        success = np.clip(0.15 * k + shifts, 0.0, 1.0)
        value = (lambda v: [float(x) for x in v]) if seeds else (lambda v: float(v[0]))
        lines.append({
            "env_steps": 1000 * (k + 1), "updates": 500 * (k + 1), "wall_time": 2.5 * (k + 1),
            "env_steps_per_s": 400.0, "updates_per_s": 200.0, "critic_loss": value(1.0 / (k + 1) + shifts),
            "eval": {"success_rate": value(success), "mean_return": value(100 * success - 50),
                     "mean_control_steps": value(10 - k + shifts), "mean_task_time": value(3.0 - 0.3 * k + shifts),
                     "episodes": value(np.full(seeds or 1, 16))},
        })
    return lines


def trace(steps: int = 3) -> dict:
    """One episode as ``seac_jax.evaluate --trace`` writes it."""
    positions = [[-0.6 + 0.4 * (i + 1), -0.5 + 0.3 * (i + 1)] for i in range(steps)]
    return {"start": [-0.6, -0.5], "goal": positions[-1], "obstacle": [0.5, -0.6], "positions": positions,
            "durations": [0.9, 0.3, 0.12][:steps] + [0.05] * max(0, steps - 3),
            "forces": [[100.0, 60.0]] * steps}


# LEARNING CURVES


def test_learning_curves_band_only_with_several_seeds(tmp_path):
    ax = plot.learning_curves({"one seed": history(None)}, metric="success_rate")
    assert not [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert ax.get_legend().get_title().get_text() == ""
    assert_drawn(ax.figure, tmp_path / "one.png")

    lines = history(3)
    ax = plot.learning_curves({"SEAC": lines, "SAC": history(None)}, metric="success_rate", x="wall_time")
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1  # the three-seed run only
    means = [np.mean(line["eval"]["success_rate"]) for line in lines]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), means)
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [line["wall_time"] for line in lines])
    band_y = bands[0].get_paths()[0].vertices[:, 1]
    assert band_y.min() == pytest.approx(min(min(line["eval"]["success_rate"]) for line in lines))
    assert band_y.max() == pytest.approx(max(max(line["eval"]["success_rate"]) for line in lines))
    assert "min-max" in ax.get_legend().get_title().get_text()
    assert ax.get_xlabel().startswith("wall-clock time (s") and ax.get_ylabel().startswith("success rate")
    assert_drawn(ax.figure, tmp_path / "three.png")


def test_learning_curves_read_report_points_files_and_run_dirs_alike(tmp_path):
    lines = history(2)
    report_points = [{"env_steps": line["env_steps"], "wall_time": line["wall_time"], **line["eval"]} for line in lines]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    curves = {"lines": lines, "report": report_points, "report run": {"curve": report_points},
              "file": tmp_path / "metrics.jsonl", "run dir": str(tmp_path)}
    fig, ax = plt.subplots()
    assert plot.learning_curves(curves, metric="mean_task_time", ax=ax) is ax
    assert len(ax.lines) == len(curves)
    for line in ax.lines[1:]:
        np.testing.assert_array_equal(line.get_ydata(), ax.lines[0].get_ydata())
    # A training metric of the log line is a curve too.
    ax = plot.learning_curves({"SEAC": lines}, metric="critic_loss")
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [np.mean(line["critic_loss"]) for line in lines])


def test_metrics_jsonl_rows_of_members_merge_and_a_sweep_splits_by_setting(tmp_path):
    from seac_jax.members import Members

    def write(run_dir, rows, members):
        run_dir.mkdir()
        (run_dir / "metrics.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
        (run_dir / "members.json").write_text(json.dumps(members.to_json()))

    # Several seeds: metrics.jsonl holds one row per member and evaluation.
    seeds = Members((0, 1))
    lines = history(2)
    write(tmp_path / "seeds", [row for line in lines for row in seeds.split(line)], seeds)
    ax = plot.learning_curves({"lines": lines, "file": tmp_path / "seeds"})
    np.testing.assert_array_equal(ax.lines[1].get_ydata(), ax.lines[0].get_ydata())
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 2

    # Two seeds x two settings: one curve per setting, of its two seeds.
    sweep = Members((0, 1), (("alpha_energy", (0.5, 2.0)),))
    lines = history(4)
    rows = [row for line in lines for row in sweep.split(line)]
    with pytest.raises(ValueError, match="several settings .4 members, 2 seeds.*split_settings"):
        plot.learning_curves({"sweep": rows})
    write(tmp_path / "sweep", rows, sweep)
    for split in (plot.split_settings(rows, ["alpha_energy"]), plot.split_settings(lines, members=sweep),
                  plot.split_settings(tmp_path / "sweep")):
        assert list(split) == ["alpha_energy=0.5", "alpha_energy=2"]
        ax = plot.learning_curves(split)
        for line, members in zip(ax.lines, ((0, 1), (2, 3))):
            expected = [np.mean([point["eval"]["success_rate"][i] for i in members]) for point in lines]
            np.testing.assert_allclose(line.get_ydata(), expected)
    with pytest.raises(ValueError, match="pass members="):
        plot.split_settings(lines, ["alpha_energy"])


def test_learning_curves_name_an_unknown_metric_and_list_the_known_ones():
    with pytest.raises(ValueError, match="SEAC: unknown metric 'succes_rate'") as err:
        plot.learning_curves({"SEAC": history(2)}, metric="succes_rate")
    assert "success_rate" in str(err.value) and "mean_task_time" in str(err.value)
    with pytest.raises(ValueError, match="unknown x 'steps'"):
        plot.learning_curves({"SEAC": history(2)}, x="steps")
    with pytest.raises(TypeError, match="list of log lines"):
        plot.learning_curves({"SEAC": 3})


def test_learning_curves_zoomed_on_a_log_axis(tmp_path):
    lines = [{"env_steps": 0, "wall_time": 1.0, "eval": {"success_rate": [0.0, 0.0]}}] + history(2)
    fig = plot.learning_curves_zoomed({"SEAC": lines}, "success_rate", (0.5, 1.0))
    full, zoom = fig.axes
    assert full.get_xscale() == zoom.get_xscale() == "log"
    assert 0 not in full.lines[0].get_xdata()  # a log axis cannot show step 0
    assert zoom.get_ylim() == (0.5, 1.0) and "min-max" in fig.get_suptitle()
    first_inside = next(line["env_steps"] for line in lines if np.mean(line["eval"]["success_rate"]) >= 0.5)
    assert zoom.get_xlim()[0] == pytest.approx(0.6 * first_inside)
    assert_drawn(fig, tmp_path / "zoom.png")


# EPISODES


def test_episode_draws_the_path_its_steps_and_their_durations(tmp_path):
    one = trace(3)
    fig = plot.episode(one)
    world, bars = fig.axes
    circles = {tuple(p.center): p.radius for p in world.patches if isinstance(p, Circle)}
    assert circles == {tuple(one["obstacle"]): 0.05, tuple(one["goal"]): 0.05}  # EnvParams' radii
    path = next(line for line in world.lines if line.get_marker() == "o")
    np.testing.assert_allclose(path.get_xydata(), [one["start"], *one["positions"]])
    assert [t.get_text() for t in world.texts] == ["0.90 s", "0.30 s", "0.12 s"]  # one trace: annotated
    np.testing.assert_allclose([b.get_height() for b in bars.patches], one["durations"])
    assert world.get_xlim() == (-1.0, 1.0) and world.get_xlabel() == "x (m)"
    assert bars.get_ylabel() == "duration of the step (s)"
    assert_drawn(fig, tmp_path / "episode.png")

    # Several algorithms on one task: paths overlaid, bars grouped, a wider world from params.
    both = {"SEAC": one, "SAC": trace(5)}
    fig = plot.episode(both, params={"world_half_size": 2.0}, styles={"SEAC": {"color": "red"}})
    world, bars = fig.axes
    assert len(bars.patches) == 3 + 5 and world.get_xlim() == (-2.0, 2.0) and not world.texts
    assert [t.get_text() for t in bars.get_legend().get_texts()] == ["SEAC", "SAC"]
    assert_drawn(fig, tmp_path / "both.png")

    fig, ax = plt.subplots()
    assert plot.episode(one, ax) is ax and not ax.containers  # the world only


def test_episode_names_what_a_trace_lacks():
    bad = {k: v for k, v in trace().items() if k != "durations"}
    with pytest.raises(ValueError, match="lacks durations"):
        plot.episode(bad)
    with pytest.raises(ValueError, match="3 positions but 2 durations"):
        plot.episode(trace(3) | {"durations": [0.5, 0.5]})


def test_episodes_one_column_per_task(tmp_path):
    fig = plot.episodes([{"A": trace(3), "B": trace(4)}, {"A": trace(2), "B": trace(3)}], suptitle="two tasks")
    assert len(fig.axes) == 4 and [ax.get_title() for ax in fig.axes[:2]] == ["task 1", "task 2"]
    assert fig.axes[2].get_legend() is not None and fig.axes[3].get_legend() is None
    assert_drawn(fig, tmp_path / "episodes.png")


@pytest.mark.slow
def test_episode_of_a_real_trace(tmp_path):
    # A trace written by seac_jax.evaluate.traces (compiles the env: ~10 s).
    import dataclasses
    import types

    import jax.numpy as jnp

    from seac_jax.env import EnvParams
    from seac_jax.evaluate import traces

    params = EnvParams(max_steps=4, substeps=2)
    policy = types.SimpleNamespace(
        meta={"env_params": {f.name: getattr(params, f.name) for f in dataclasses.fields(params)},
              "fixed_duration": None},
        jax_act=lambda obs: jnp.tile(jnp.array([0.0, -0.5, 0.5]), (obs.shape[0], 1)),
    )
    (real,) = json.loads(json.dumps(traces(policy, 1, 0)))  # as read back from disk
    fig = plot.episode(real, params=params)
    assert len(fig.axes[1].patches) == len(real["durations"]) >= 1
    assert_drawn(fig, tmp_path / "real.png")


# CONTROL STEPS, TRADE-OFF, TABLE


def test_control_steps_marks_the_median_and_counts_hidden_tasks(tmp_path):
    per_task = {"SEAC": [[2, 2, 3, 2, 500]] * 2, "SAC": np.array([4, 5, 6, 4, 4])}
    ax = plot.control_steps(per_task, colors={"SEAC": "red"})
    medians = [line for line in ax.lines if line.get_linewidth() == 2]
    assert [float(np.mean(m.get_ydata())) for m in medians] == [2.0, 4.0]
    assert [len(c.get_offsets()) for c in ax.collections] == [8, 5]  # the two time-outs are not drawn
    notes = [t.get_text() for t in ax.texts]
    assert notes[0].startswith("median 2, mean 101.80") and "2 tasks > 30 not drawn (max 500)" in notes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["SEAC", "SAC"]
    assert_drawn(ax.figure, tmp_path / "steps.png")
    with pytest.raises(ValueError, match="PPO: no control steps"):
        plot.control_steps({"PPO": []})


def sweep_table(seeds=(0, 1)) -> list[dict]:
    rows = []
    for alpha in (4.0, 0.5, 1.0):  # out of order on purpose
        for seed in seeds:
            rows.append({"seed": seed, "alpha_energy": alpha, "alpha_time": 1.0, "success_rate": 1.0,
                         "mean_task_time": 0.8 + 0.1 * alpha + 0.02 * seed,
                         "mean_control_steps": 4.0 - 0.5 * alpha + 0.3 * seed, "mean_return": 90.0})
    return rows


def test_tradeoff_has_one_point_per_setting_at_the_seeds_mean(tmp_path):
    table = sweep_table()
    ax = plot.tradeoff(table, mark={"paper SEAC": (0.9, 3.0)})
    means = ax.lines[0].get_xydata()
    for (alpha, point) in zip((0.5, 1.0, 4.0), means):  # joined in the order of alpha_energy
        rows = [r for r in table if r["alpha_energy"] == alpha]
        assert point == pytest.approx([np.mean([r["mean_task_time"] for r in rows]),
                                       np.mean([r["mean_control_steps"] for r in rows])])
    assert [t.get_text() for t in ax.texts] == ["alpha_energy=0.5", "alpha_energy=1", "alpha_energy=4"]
    assert [c for c in ax.collections if isinstance(c, LineCollection)]  # min-max bars over the two seeds
    marks = [line for line in ax.lines if line.get_label() == "paper SEAC"]
    assert len(marks) == 1 and tuple(marks[0].get_xydata()[0]) == (0.9, 3.0)
    assert ax.get_xlabel() == "average task time (s)" and ax.get_ylabel() == "average control steps per task"
    assert_drawn(ax.figure, tmp_path / "tradeoff.png")

    single = plot.tradeoff(sweep_table(seeds=(0,)), by=("alpha_energy", "alpha_time"))
    assert not [c for c in single.collections if isinstance(c, LineCollection)]  # one seed: no bars
    assert single.texts[0].get_text() == "alpha_energy=0.5, alpha_time=1"


def test_tradeoff_names_bad_input():
    with pytest.raises(ValueError, match="row 0 lacks 'mean_energy'"):
        plot.tradeoff(sweep_table(), y="mean_energy")
    rows = sweep_table() + [dict(sweep_table()[0], alpha_time=2.0)]
    with pytest.raises(ValueError, match="several rows of one seed at alpha_energy=4"):
        plot.tradeoff(rows)
    with pytest.raises(ValueError, match="no rows"):
        plot.tradeoff([])


def test_table_draws_text_cells(tmp_path):
    ax = plot.table([["1", "2"], ["3", "4"]], ["a", "b"], ["SEAC", "SAC"], title="results")
    assert_drawn(ax.figure, tmp_path / "table.png")
    with pytest.raises(ValueError, match="row 'b' has 1 cells but there are 2"):
        plot.table([["1", "2"], ["3"]], ["a", "b"], ["SEAC", "SAC"])


# THE REPORT AND THE OPTIONAL DEPENDENCY


def report_data() -> dict:
    """The part of report.json that the report's figures read, for two algorithms."""
    summary = {"success_rate": 0.95, "crash_rate": 0.03, "timeout_rate": 0.02, "mean_return": 91.0,
               "mean_control_steps": 3.2, "median_control_steps": 3.0, "mean_task_time": 0.95,
               "energy_per_task": 3.2}
    points = [{"env_steps": line["env_steps"], "wall_time": line["wall_time"], **line["eval"]} for line in history(2)]
    runs = {}
    for algo in ("seac", "sac"):
        runs[algo] = {"seeds": [0, 1], "curve": points, "traces": [trace(3), trace(4)],
                      "tasks100": {"control_steps": [[2, 3, 3, 500], [2, 2, 4, 3]]}, "eval1000": [summary, summary],
                      "policy": {"file_bytes": 9000, "param_bytes": 8000, "decision_flops": 4000, "decision_us": 9.0},
                      "train_wall_s": 60.0, "env_steps": 6000}
    peer = {"curve": [{"env_steps": 0, "wall_time": 1.0, "mean_return": -900.0, "mean_task_time": 90.0},
                      {"env_steps": 4000, "wall_time": 9.0, "mean_return": 85.0, "mean_task_time": 1.2}]}
    return {"settings": {"tasks_few": 4, "tasks_many": 1000, "joules_per_flop": 3e-10},
            "paper": {"seac": {"mean_return": 95.0}}, "algorithms": runs, "peers": {"brax_sac_5hz": peer}}


def test_the_report_draws_its_five_figures_through_seac_jax_plot(tmp_path):
    from benchmarks.report.figures import draw_all

    files = draw_all(report_data(), str(tmp_path))
    assert sorted(files.values()) == sorted(
        ["return.png", "task_time.png", "control_rate.png", "control_steps.png", "results_table.png"])
    for name in files.values():
        image = mpimg.imread(tmp_path / name)[..., :3]
        assert (image < 0.95).any(axis=-1).mean() > 0.02, name
    assert not plt.get_fignums()  # every figure was closed after saving


def test_matplotlib_is_imported_only_to_draw():
    code = ("import sys, seac_jax, seac_jax.plot; "
            "assert 'matplotlib' not in sys.modules, 'imported at import time'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_missing_matplotlib_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(ImportError, match=r'pip install -e "\.\[report\]"'):
        canvas.pyplot()
