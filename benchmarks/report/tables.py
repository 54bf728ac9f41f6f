"""Markdown tables from report.json's data: results, time to solve, the race, peers, throughput."""

from __future__ import annotations

import math

import numpy as np

from benchmarks.report.labels import LABELS, PEER_ALGOS, SUCCESS_LEVELS, task_counts
from seac_jax.configs import config_from_json
from seac_jax.learning_curve import first_reaching
from seac_jax.plan import step_plan


def _fmt(value, digits: int = 3, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        if abs(value) >= 10 ** digits:  # large: whole numbers with separators, not 1.2e+05
            return f"{value:,.0f}{unit}"
        return f"{value:.{digits}g}{unit}"
    return f"{value}{unit}"


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def main_table(data: dict) -> list[dict]:
    """Rows of the results table: ours (mean over seeds, the many tasks) beside the paper."""
    rows = []
    for algo, run in data["algorithms"].items():
        ev = run["eval1000"]
        steps100 = np.asarray(run["tasks100"]["control_steps"], np.float64)
        pol = run["policy"]
        paper = data["paper"].get(algo, {})
        mean_steps = _mean([e["mean_control_steps"] for e in ev])
        rows.append({
            "algo": algo,
            "success_rate": _mean([e["success_rate"] for e in ev]),
            "crash_rate": _mean([e["crash_rate"] for e in ev]),
            "timeout_rate": _mean([e["timeout_rate"] for e in ev]),
            "mean_return": _mean([e["mean_return"] for e in ev]),
            "paper_return": paper.get("mean_return"),
            "median_control_steps": _mean([e["median_control_steps"] for e in ev]),
            "median_control_steps_100": float(np.median(steps100)),
            "paper_median_steps": paper.get("median_control_steps"),
            "mean_control_steps": mean_steps,
            "mean_task_time": _mean([e["mean_task_time"] for e in ev]),
            "paper_task_time": paper.get("mean_task_time"),
            "energy_per_task": _mean([e["energy_per_task"] for e in ev]),
            "compute_joules_per_task": mean_steps * pol["decision_flops"] * data["settings"]["joules_per_flop"],
            "decision_us_per_task": mean_steps * pol["decision_us"],
            "model_bytes": pol["file_bytes"],
            "param_bytes": pol["param_bytes"],
            "paper_model_kb": paper.get("model_kb"),
            "decision_flops": pol["decision_flops"],
            "train_wall_s": run["train_wall_s"],
            "env_steps": run["env_steps"],
        })
    return rows


def _success_cell(row: dict) -> str:
    """A results row's success rate as the tables show it."""
    return _fmt(100 * row["success_rate"], 4, "%")


def _crash_cell(row: dict) -> str:
    """A results row's crash rate as the tables show it."""
    return _fmt(100 * row["crash_rate"], 3, "%")


def results_table(data: dict) -> str:
    """The results table: ours on the many tasks (mean over seeds) beside the paper's numbers."""
    rows = main_table(data)
    few, many = task_counts(data)
    return _markdown(
        ["", *[LABELS[r["algo"]] for r in rows]],
        [
            [f"success ({many} tasks)", *[_success_cell(r) for r in rows]],
            ["crash", *[_crash_cell(r) for r in rows]],
            ["time-out", *[_fmt(100 * r["timeout_rate"], 3, "%") for r in rows]],
            ["mean return (paper)", *[f"{_fmt(r['mean_return'], 4)} ({_fmt(r['paper_return'])})" for r in rows]],
            [f"median control steps, {many} / {few} tasks (paper, 100)",
             *[f"{_fmt(r['median_control_steps'])} / {_fmt(r['median_control_steps_100'])} ({_fmt(r['paper_median_steps'])})" for r in rows]],
            ["mean control steps", *[_fmt(r["mean_control_steps"], 3) for r in rows]],
            ["mean task time (paper)", *[f"{_fmt(r['mean_task_time'], 3, ' s')} ({_fmt(r['paper_task_time'], 2, ' s')})" for r in rows]],
            ["energy per task (paper's count: 1 per control step)", *[_fmt(r["energy_per_task"], 3) for r in rows]],
            ["estimated compute energy per task", *[_fmt(r["compute_joules_per_task"] * 1e6, 3, " uJ") for r in rows]],
            ["measured decision time per task (NumPy)", *[_fmt(r["decision_us_per_task"], 3, " us") for r in rows]],
            ["exported policy file (paper: its (256, 256) PyTorch model)",
             *[f"{r['model_bytes']:,} B ({_fmt(r['paper_model_kb'], 4, ' KB')})" for r in rows]],
            ["decision FLOPs", *[f"{r['decision_flops']:,}" for r in rows]],
            ["env steps trained (per seed)", *[f"{r['env_steps']:,}" for r in rows]],
            [f"wall time to train ({len(data['settings']['seeds'])} seeds vmapped)", *[_fmt(r["train_wall_s"], 3, " s") for r in rows]],
        ],
    )


def _paper(value, digits: int = 3) -> str:
    """The paper's number in brackets after ours, or nothing where the paper has none."""
    return f" ({_fmt(value, digits)})" if value else ""


def _count(value: int | None) -> str:
    """A count with thousands separators, or "-" for none."""
    return "-" if value is None else f"{value:,}"


def race_cell(race: dict, algo: str, leg: str) -> str:
    """One leg's time to the race's level for ``algo``: the mean over its seeds, or how many never reached it."""
    times = [r[leg]["time_to_level"] for r in race["rows"] if r["algo"] == algo]
    if not times:
        return "-"
    missed = sum(t is None for t in times)
    if missed == len(times):
        return "not reached"
    if missed:
        return f"not reached by {missed} of {len(times)} seeds"
    return _fmt(float(np.mean(times)), 3, " s")


def _race_time(value: float | None) -> str:
    return "not reached" if value is None else _fmt(value, 3, " s")


def race_table(race: dict) -> str:
    """The race to the level: one seed each, nothing compiled, ours (and ours again, cache warm) against Brax's trainer."""
    level = f"{race['level']:.0%}"
    rows = []
    for r in race["rows"]:
        brax, cold = r["brax"]["time_to_level"], r["ours_cold"]["time_to_level"]
        rows.append([LABELS[r["algo"]], r["brax_name"].replace("_", " "), str(r["seed"]), _count(r["eval_every"]),
                     _race_time(brax), _race_time(cold), _race_time(r["ours_warm"]["time_to_level"]),
                     _fmt(brax / cold if brax and cold else None, 3, "x"),
                     f"{_count(r['brax']['steps_to_level'])} / {_count(r['ours_cold']['steps_to_level'])}",
                     f"{_fmt(r['brax']['first_eval_s'], 3, ' s')} / {_fmt(r['ours_cold']['first_eval_s'], 3, ' s')}"])
    return _markdown(["ours", "Brax's trainer", "seed", "env steps between evaluations", f"Brax's to {level}",
                      f"ours to {level}, nothing compiled", "ours, compilation cache warm", "Brax's / ours",
                      f"env steps to {level}: Brax's / ours", "first evaluation: Brax's / ours"], rows)


def summary_table(data: dict) -> str:
    """The headline table (README): quality beside the paper, and time to 95% success beside Brax's trainer
    (from the race, one seed each from a cold start, where the report has one)."""
    rows = main_table(data)
    _, many = task_counts(data)
    seeds = len(data["settings"]["seeds"])
    race = data.get("race")
    if race is not None:
        race_seeds = len({r["seed"] for r in race["rows"]})
        brax_row = [f"to {race['level']:.0%} success, nothing compiled: ours / Brax's trainer "
                    f"(race, {race_seeds} seed{'s' if race_seeds > 1 else ''}{', mean' if race_seeds > 1 else ''})",
                    *[f"{race_cell(race, r['algo'], 'ours_cold')} / {race_cell(race, r['algo'], 'brax')}" for r in rows]]
    else:
        brax_to_95 = {PEER_ALGOS[name]: first_reaching(run["curve"], 0.95) for name, run in data.get("peers", {}).items()}
        brax_row = ["Brax's trainer on the same env, to 95% (1 seed)", *[_fmt(brax_to_95.get(r["algo"]), 3, " s") for r in rows]]
    return _markdown(
        ["", *[LABELS[r["algo"]] for r in rows]],
        [
            [f"success / crash ({many} tasks)", *[f"{_success_cell(r)} / {_crash_cell(r)}" for r in rows]],
            ["mean return (paper)", *[_fmt(r["mean_return"], 3) + _paper(r["paper_return"]) for r in rows]],
            ["median / mean control steps (paper median)",
             *[f"{_fmt(r['median_control_steps'])} / {_fmt(r['mean_control_steps'], 3)}" + _paper(r["paper_median_steps"]) for r in rows]],
            ["mean task time (paper)", *[_fmt(r["mean_task_time"], 3, " s") + _paper(r["paper_task_time"], 2) for r in rows]],
            [f"wall time to 95% success ({seeds} seed{'s' if seeds > 1 else ''} vmapped, their mean)",
             *[_fmt(data["algorithms"][r["algo"]]["time_to"].get("0.95"), 3, " s") for r in rows]],
            brax_row,
            [f"training wall time, {seeds} seed{'s' if seeds > 1 else ''} vmapped", *[_fmt(r["train_wall_s"], 3, " s") for r in rows]],
        ],
    )


def _markdown(headers: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "| " + " | ".join(["---"] + ["---:"] * (len(headers) - 1)) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _eval_timing(curve: list[dict]) -> tuple[float | None, float | None]:
    """(wall time of the first evaluation, median seconds between evaluations)."""
    times = [p["wall_time"] for p in curve]
    if not times:
        return None, None
    return times[0], (float(np.median(np.diff(times))) if len(times) > 1 else None)


def _programs(run: dict) -> str:
    """The programs a training run loaded from the compilation cache and compiled, as "loaded / compiled"."""
    use = run.get("compilation")
    return "-" if use is None else f"{use['loaded']} / {use['compiled']}"


def records_programs(data: dict) -> bool:
    """Whether the report counted the programs its training runs loaded from the compilation cache."""
    return any("compilation" in run for run in [*data["algorithms"].values(), *data["peers"].values()])


def time_to_table(data: dict) -> str:
    """Time to solve: wall seconds until evaluation success first reached each level, ours and Brax's.

    Reports that recorded it add the programs each run loaded from the persistent compilation
    cache and compiled: a run that loads its programs reaches its first evaluation sooner, so
    its times are not those of a first run.
    """
    with_programs = records_programs(data)
    rows = []
    for algo, run in data["algorithms"].items():
        seed0 = first_reaching(run["curve"], 0.95, seed=0)
        first, interval = _eval_timing(run["curve"])
        rows.append([f"ours: {LABELS[algo]}"] + [_fmt(run["time_to"].get(str(lv)), 3, " s") for lv in SUCCESS_LEVELS]
                    + [_fmt(seed0, 3, " s"), _fmt(first, 3, " s"), _fmt(interval, 2, " s"),
                       _fmt(run["train_wall_s"], 3, " s")] + ([_programs(run)] if with_programs else []))
    for name, run in data["peers"].items():
        cells = [_fmt(first_reaching(run["curve"], lv), 3, " s") for lv in SUCCESS_LEVELS]
        first, interval = _eval_timing(run["curve"])
        suffix = " (budget)" if run["stopped_by_budget"] else ""
        rows.append([name.replace("_", " ")] + cells + [cells[-1], _fmt(first, 3, " s"), _fmt(interval, 2, " s"),
                                                       _fmt(run["wall_s"], 3, " s") + suffix]
                    + ([_programs(run)] if with_programs else []))
    return _markdown(["trainer", "to 90% success", "to 95% success", "seed 0 to 95%", "first evaluation",
                      "between evaluations", "wall time of the run"]
                     + (["programs loaded from the cache / compiled"] if with_programs else []), rows)


def peer_table(data: dict) -> str:
    """Peers beside ours: env steps/s, updates/s and time to 95% success, with the ratios."""
    ours = data["algorithms"]
    # Ours, measured over the whole training run (evaluations and compilation included).
    def our_rates(algo):
        run = ours[algo]
        steps, wall = run["env_steps"], run["train_wall_s"]
        seeds = len(run["seeds"])
        cfg = run["config"]
        plan = step_plan(config_from_json(cfg))
        upd = plan.updates_per_iteration / plan.steps_per_iteration
        return steps * seeds / wall, steps * seeds * upd / wall

    rows = []
    for name, run in data["peers"].items():
        algo = PEER_ALGOS[name]
        sps, ups = our_rates(algo)
        ours_t = ours[algo]["time_to"].get("0.95")
        theirs_t = first_reaching(run["curve"], 0.95)
        rows.append([
            name.replace("_", " "), LABELS[algo],
            _fmt(run["env_steps_per_s"], 3), _fmt(sps, 3), _fmt(sps / run["env_steps_per_s"] if run["env_steps_per_s"] else None, 3, "x"),
            _fmt(run["updates_per_s"], 3), _fmt(ups, 3), _fmt(ups / run["updates_per_s"] if run["updates_per_s"] else None, 3, "x"),
            _fmt(theirs_t, 3, " s"), _fmt(ours_t, 3, " s"),
            _fmt(theirs_t / ours_t if theirs_t and ours_t else None, 3, "x"),
        ])
    loop = data["python_loop"]
    sps, ups = our_rates("seac")
    cfg = ours["seac"]["config"]
    steps_95 = first_reaching(ours["seac"]["curve"], 0.95, at="env_steps")
    est = None
    if steps_95 is not None:
        est = steps_95 / loop["env_steps_per_s"] + steps_95 * cfg["updates_per_step"] / cfg["num_envs"] / loop["updates_per_s"]
    ours_t = ours["seac"]["time_to"].get("0.95")
    rows.append([
        "single-env Python loop", "SEAC", _fmt(loop["env_steps_per_s"], 3), _fmt(sps, 3), _fmt(sps / loop["env_steps_per_s"], 3, "x"),
        _fmt(loop["updates_per_s"], 3) + "*", _fmt(ups, 3), "-",
        _fmt(est, 3, " s") + " (est.)" if est else "-", _fmt(ours_t, 3, " s"),
        _fmt(est / ours_t if est and ours_t else None, 3, "x"),
    ])
    return _markdown(
        ["peer", "vs ours", "peer env steps/s", "ours", "ours / peer", "peer updates/s", "ours", "ours / peer",
         "peer to 95%", "ours to 95%", "peer / ours"], rows)


def env_throughput_table(env: dict) -> str:
    """The env benchmark's table (``benchmarks.env_throughput``'s result: report.json's or results/'s)."""
    return _markdown(
        ["envs", "devices", "exact env steps/s", "exact, 1 device", "vmap / batch", "minimal JAX", "minimal NumPy",
         "exact / NumPy", "compile s"],
        [[str(r["num_envs"]), str(r.get("devices", 1)), _fmt(r["exact_steps_per_s"]),
          _fmt(r.get("exact_one_device_steps_per_s")), _fmt(r.get("vmap_over_batch"), 2, "x"), _fmt(r["minimal_jax_steps_per_s"]),
          _fmt(r["minimal_numpy_steps_per_s"]), _fmt(r["exact_over_numpy"], 2, "x"),
          _fmt(r.get("exact_compile_s"), 2)] for r in env.get("rows", [])])


def throughput_tables(data: dict) -> str:
    """The env and training throughput tables (with the env benchmark's note)."""
    note = data["throughput"]["env"].get("note")
    parts = [f"Env throughput: {note}."] if note else []
    parts += [env_throughput_table(data["throughput"]["env"])]
    train_rows = data["throughput"]["train"].get("rows", [])
    if train_rows:
        parts.append(_markdown(
            ["algo", "preset", "updates/s", "env steps/s", "compile s", "share of matmul FLOP rate"],
            [[r["algo"], r["preset"], _fmt(r.get("updates_per_s")), _fmt(r.get("env_steps_per_s")),
              _fmt(r.get("compile_s"), 2), _fmt(r.get("share_of_matmul_rate"), 2)] for r in train_rows]))
    scale_rows = data["throughput"].get("scale", {}).get("rows", [])
    if scale_rows:
        parts.append("Training over devices and processes (`benchmarks/scale.py`; ratios to the first row of each "
                     "layout: one device, or one process on one core):")
        parts.append(_markdown(
            ["algo", "layout", "devices", "env steps/s", "ratio", "updates/s", "ratio", "first chunk s"],
            [[r["algo"], r["layout"], str(r["devices"]), _fmt(r["env_steps_per_s"]), _fmt(r["env_steps_ratio"], 2, "x"),
              _fmt(r["updates_per_s"]), _fmt(r["updates_ratio"], 2, "x"), _fmt(r["first_chunk_s"], 1)]
             for r in scale_rows]))
    return "\n\n".join(parts)
