"""The paper's experiment on our env, side by side with peers, as a report with figures.

    python -m benchmarks.report --out reports/NAME [--seeds N] [--budget-minutes M]
    python -m benchmarks.report --from-json reports/NAME/report.json [--out DIR]

Trains SEAC, SAC (5 Hz), PPO (5 Hz) and elastic PPO on their default presets with N seeds
each (the seeds of one algorithm vmapped in one program), evaluates every seed on the same
100 tasks (one task seed for all algorithms, as the paper does) and on 1000 more, runs Brax's
own SAC and PPO trainers on the same env (5 Hz and elastic), a single-env Python loop, and
the env and training throughput benchmarks, and writes ``report.md``, five PNG figures and
``report.json`` (every number; ``--from-json`` redraws figures and tables from it without
training).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import jax
import numpy as np

from benchmarks import peers, train_throughput
from benchmarks.results_io import machine_info
from benchmarks.seeds import evaluate_seeds, time_to, train_seeds
from seac_jax import policy as policy_module
from seac_jax.configs import preset
from seac_jax.evaluate import traces
from seac_jax.rollout import summarize
from seac_jax.train import make_algorithm

ALGOS = ("seac", "sac", "eppo", "ppo")
LABELS = {"seac": "SEAC", "sac": "SAC (5 Hz)", "eppo": "elastic PPO", "ppo": "PPO (5 Hz)"}
# The 100 tasks every algorithm meets (the paper's "one uniform seed"), and 1000 others.
TASKS_100_SEED = 2024
TASKS_1000_SEED = 2025
EXAMPLE_TASKS = 4
SUCCESS_LEVELS = (0.9, 0.95)
# Compute energy per decision is estimated, not measured: an embedded board of the Raspberry
# Pi 4 class reaches ~13 GFLOP/s float32 at ~4 W, about 0.3 nJ per FLOP.
JOULES_PER_FLOP = 3e-10
# The paper's numbers (REFERENCE.md; read off its figures, 1.2 M steps, one env).
PAPER = {
    "seac": {"mean_return": 95.0, "median_control_steps": 3, "mean_task_time": 0.9, "model_kb": 282.5},
    "sac": {"mean_return": 92.5, "median_control_steps": 4, "mean_task_time": 0.9, "model_kb": 280.5},
    "ppo": {"mean_return": 91.0, "median_control_steps": 4, "mean_task_time": 0.9},
    "eppo": {},
}


def tiny_overrides(algo: str) -> dict:
    """Settings for a smoke run of a few thousand steps (the end-to-end test)."""
    common = dict(num_envs=16, actor_widths=(16,), critic_widths=(16,), eval_episodes=16, substeps=4)
    if algo in ("seac", "sac"):
        return common | dict(total_steps=2048, batch_size=32, buffer_size=1024, warmup_steps=64,
                             updates_per_step=2, eval_every=512)
    return common | dict(total_steps=4096, unroll_length=8, minibatches=2, eval_every=1024)


def _decision_us(pol, repeats: int = 2000) -> float:
    obs = np.zeros(11, np.float32)
    pol.act(obs)
    start = time.perf_counter()
    for _ in range(repeats):
        pol.act(obs)
    return (time.perf_counter() - start) / repeats * 1e6


def run_algorithm(algo: str, seeds: list[int], budget_s: float, out_dir: str, tiny: bool,
                  say: Callable[[str], None]) -> dict:
    """Train, evaluate and export one algorithm; every number the report needs from it."""
    config = preset("default", algo, **(tiny_overrides(algo) if tiny else {}))
    runs = train_seeds(config, seeds, budget_s=budget_s, progress=say)
    tasks100 = evaluate_seeds(runs, jax.random.key(TASKS_100_SEED), 100)
    tasks1000 = evaluate_seeds(runs, jax.random.key(TASKS_1000_SEED), 1000)
    per_seed_1000 = [summarize(jax.tree.map(lambda x, i=i: x[i], tasks1000)) for i in range(len(seeds))]
    path = os.path.join(out_dir, "policies", f"{algo}.npz")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    policy_module.export(runs.state(0), path, make_algorithm(config).env.params)
    pol = policy_module.load(path)
    return {
        "config": config.to_json(),
        "seeds": seeds,
        "curve": runs.curve,
        "train_wall_s": runs.wall_s,
        "stopped_by_budget": runs.stopped_by_budget,
        "env_steps": runs.curve[-1]["env_steps"] if runs.curve else 0,
        "time_to": {str(level): time_to(runs.curve, level) for level in SUCCESS_LEVELS},
        "tasks100": {
            "control_steps": tasks100.control_steps.tolist(),
            "reached_goal": tasks100.reached_goal.tolist(),
            "task_time": tasks100.task_time.tolist(),
            "episode_return": tasks100.episode_return.tolist(),
        },
        "eval1000": per_seed_1000,
        "policy": {
            "file": os.path.relpath(path, out_dir),
            "file_bytes": os.path.getsize(path),
            "param_bytes": pol.param_bytes,
            "decision_flops": pol.decision_flops,
            "decision_us": _decision_us(pol, 200 if tiny else 2000),
        },
        "traces": traces(pol, EXAMPLE_TASKS, TASKS_100_SEED),
    }


def _env_throughput(args: list[str], out: str | None) -> dict:
    """``benchmarks.env_throughput`` in a process of its own; its result (also written to ``out``).

    In this process JAX has started with one CPU device (training uses one), so an in-process
    run would split no envs over the cores and report less than the benchmark run alone
    (2026-12-14: 3.1 vs 7.5 M steps/s at 4 096 envs). A fresh process gets one device per core.
    """
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        path = out or os.path.join(tmp, "env_throughput.json")
        subprocess.run([sys.executable, "-m", "benchmarks.env_throughput", *args, "--out", os.path.abspath(path)],
                       check=True, cwd=root)
        with open(path) as f:
            return json.load(f)


def run_throughput(tiny: bool) -> dict:
    """The env and training throughput benchmarks (written to their own files too)."""
    results = {}
    if tiny:
        results["env"] = _env_throughput(["--sizes", "4", "32", "--steps", "5", "--min-seconds", "0.05"], None)
        results["train"] = train_throughput.main(["--tiny", "--num-envs", "8", "--algos", "sac", "eppo",
                                                  "--presets", "default", "--out", os.devnull])
    else:
        results["env"] = _env_throughput(["--sizes", "1", "256", "1024", "4096", "16384", "65536"],
                                         os.path.join("results", "env_throughput.json"))
        results["train"] = train_throughput.main(["--out", os.path.join("results", "train_throughput.json")])
    return results


def _load_partial(path: str, settings: dict) -> dict | None:
    """The stages a killed report run finished, if its settings match this run's."""
    if not os.path.exists(path):
        return None
    with open(path) as f:
        data = json.load(f)
    same = ("seeds", "budget_minutes", "peer_budget_minutes", "tiny", "tasks100_seed", "tasks1000_seed")
    changed = [f"{k}: {data['settings'].get(k)!r} -> {settings[k]!r}" for k in same
               if data["settings"].get(k) != settings[k]]
    if changed:
        raise SystemExit(f"error: cannot resume {path}: settings changed ({'; '.join(changed)}); "
                         "use the same flags or another --out")
    return data


def collect(args: argparse.Namespace, say: Callable[[str], None]) -> dict:
    """Run everything and return the report's JSON (with ``args.resume``, skip finished stages)."""
    started = time.perf_counter()
    seeds = list(range(args.seeds))
    budget_s = args.budget_minutes * 60
    settings = {"seeds": seeds, "budget_minutes": args.budget_minutes, "peer_budget_minutes": args.peer_budget_minutes,
                "tiny": args.tiny, "tasks100_seed": TASKS_100_SEED, "tasks1000_seed": TASKS_1000_SEED,
                "joules_per_flop": JOULES_PER_FLOP, "argv": sys.argv[1:]}
    partial = os.path.join(args.out, "partial.json")
    earlier = _load_partial(partial, settings) if getattr(args, "resume", False) else None
    data: dict = {
        "settings": settings,
        "machine": machine_info(),
        "paper": PAPER,
        "algorithms": {},
    }
    elapsed_before = 0.0
    if earlier is not None:
        data["algorithms"] = earlier["algorithms"]
        if "peers" in earlier:
            data["peers"] = earlier["peers"]
        elapsed_before = earlier.get("elapsed_s", 0.0)
        data["settings"]["resumed_after"] = earlier["done"]
        say(f"resuming {partial}: done up to {earlier['done']} ({elapsed_before:.0f} s spent before)")

    def keep(stage: str) -> None:
        # What is done so far survives a crash or kill of a later stage (--resume goes on).
        elapsed = elapsed_before + time.perf_counter() - started
        tmp = partial + ".tmp"
        with open(tmp, "w") as f:
            json.dump({**data, "done": stage, "elapsed_s": elapsed}, f)
        os.replace(tmp, partial)  # atomic: a kill during the write keeps the previous file

    for algo in ALGOS:
        if algo in data["algorithms"]:
            continue
        say(f"== training {LABELS[algo]} ({len(seeds)} seed(s) vmapped)")
        data["algorithms"][algo] = run_algorithm(algo, seeds, budget_s, args.out, args.tiny, say)
        keep(algo)
    if "peers" not in data:
        say("== Brax's trainers on the same env")
        data["peers"] = peers.brax_trainers(
            args.peer_budget_minutes * 60, progress=say,
            num_timesteps=4096 if args.tiny else None, tiny=args.tiny,
        )
        keep("peers")
    say("== single-env Python loop")
    data["python_loop"] = peers.python_loop(seconds=0.5 if args.tiny else 10.0, small=args.tiny)
    say("== throughput benchmarks")
    data["throughput"] = run_throughput(args.tiny)
    data["total_wall_s"] = elapsed_before + time.perf_counter() - started
    os.remove(partial)
    return data


# ---------------------------------------------------------------------------------- tables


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
    """Rows of the results table: ours (mean over seeds, 1000 tasks) beside the paper."""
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


def _time_to_table(data: dict) -> str:
    rows = []
    for algo, run in data["algorithms"].items():
        seed0 = next((p["wall_time"] for p in run["curve"] if np.atleast_1d(p["success_rate"])[0] >= 0.95), None)
        first, interval = _eval_timing(run["curve"])
        rows.append([f"ours: {LABELS[algo]}"] + [_fmt(run["time_to"].get(str(lv)), 3, " s") for lv in SUCCESS_LEVELS]
                    + [_fmt(seed0, 3, " s"), _fmt(first, 3, " s"), _fmt(interval, 2, " s"),
                       _fmt(run["train_wall_s"], 3, " s")])
    for name, run in data["peers"].items():
        cells = [_fmt(peer_time_to(run, lv), 3, " s") for lv in SUCCESS_LEVELS]
        first, interval = _eval_timing(run["curve"])
        suffix = " (budget)" if run["stopped_by_budget"] else ""
        rows.append([name.replace("_", " ")] + cells + [cells[-1], _fmt(first, 3, " s"), _fmt(interval, 2, " s"),
                                                       _fmt(run["wall_s"], 3, " s") + suffix])
    return _markdown(["trainer", "to 90% success", "to 95% success", "seed 0 to 95%", "first evaluation",
                      "between evaluations", "wall time of the run"], rows)


def peer_time_to(run: dict, level: float) -> float | None:
    """Wall seconds until a Brax run's evaluation success first reached ``level``."""
    return next((p["wall_time"] for p in run["curve"] if p["success_rate"] >= level), None)


def _peer_table(data: dict) -> str:
    ours = data["algorithms"]
    # Ours, measured over the whole training run (evaluations and compilation included).
    def our_rates(algo):
        run = ours[algo]
        steps, wall = run["env_steps"], run["train_wall_s"]
        seeds = len(run["seeds"])
        cfg = run["config"]
        if algo in ("seac", "sac"):
            upd = cfg["updates_per_step"] / cfg["num_envs"]
        else:
            upd = cfg["epochs"] * cfg["minibatches"] / (cfg["num_envs"] * cfg["unroll_length"])
        return steps * seeds / wall, steps * seeds * upd / wall

    pairs = {"brax_sac_5hz": "sac", "brax_sac_elastic": "seac", "brax_ppo_5hz": "ppo", "brax_ppo_elastic": "eppo"}
    rows = []
    for name, run in data["peers"].items():
        algo = pairs[name]
        sps, ups = our_rates(algo)
        ours_t = ours[algo]["time_to"].get("0.95")
        theirs_t = peer_time_to(run, 0.95)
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
    curve = ours["seac"]["curve"]
    steps_95 = next((p["env_steps"] for p in curve if np.mean(p["success_rate"]) >= 0.95), None)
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


def _throughput_tables(data: dict) -> str:
    env_rows = data["throughput"]["env"].get("rows", [])
    note = data["throughput"]["env"].get("note")
    parts = [f"Env throughput: {note}."] if note else []
    parts += [_markdown(
        ["envs", "devices", "exact env steps/s", "exact, 1 device", "minimal JAX", "minimal NumPy", "exact / NumPy", "compile s"],
        [[str(r["num_envs"]), str(r.get("devices", 1)), _fmt(r["exact_steps_per_s"]),
          _fmt(r.get("exact_one_device_steps_per_s")), _fmt(r["minimal_jax_steps_per_s"]),
          _fmt(r["minimal_numpy_steps_per_s"]), _fmt(r["exact_over_numpy"], 2, "x"),
          _fmt(r.get("exact_compile_s"), 2)] for r in env_rows])]
    train_rows = data["throughput"]["train"].get("rows", [])
    if train_rows:
        parts.append(_markdown(
            ["algo", "preset", "updates/s", "env steps/s", "compile s", "share of matmul FLOP rate"],
            [[r["algo"], r["preset"], _fmt(r.get("updates_per_s")), _fmt(r.get("env_steps_per_s")),
              _fmt(r.get("compile_s"), 2), _fmt(r.get("share_of_matmul_rate"), 2)] for r in train_rows]))
    return "\n\n".join(parts)


def write_markdown(data: dict, out_dir: str, figures: dict[str, str]) -> str:
    """report.md from the JSON and the figure files."""
    rows = main_table(data)
    s = data["settings"]
    table = _markdown(
        ["", *[LABELS[r["algo"]] for r in rows]],
        [
            ["success (1000 tasks)", *[_fmt(100 * r["success_rate"], 4, "%") for r in rows]],
            ["crash", *[_fmt(100 * r["crash_rate"], 3, "%") for r in rows]],
            ["time-out", *[_fmt(100 * r["timeout_rate"], 3, "%") for r in rows]],
            ["mean return (paper)", *[f"{_fmt(r['mean_return'], 4)} ({_fmt(r['paper_return'])})" for r in rows]],
            ["median control steps, 1000 / 100 tasks (paper, 100)",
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
            [f"wall time to train ({len(s['seeds'])} seeds vmapped)", *[_fmt(r["train_wall_s"], 3, " s") for r in rows]],
        ],
    )
    budget_notes = [LABELS[a] for a, r in data["algorithms"].items() if r["stopped_by_budget"]]
    resumed = (f" (resumed after the stage '{s['resumed_after']}' of a killed run; the time counts both parts)"
               if s.get("resumed_after") else "")
    md = f"""# SEAC on the point-mass task: report

Made by `python -m benchmarks.report {' '.join(s['argv'])}` in {data['total_wall_s'] / 60:.1f} minutes{resumed} on
{data['machine']['cpu_count']} CPU cores ({data['machine']['machine']}, jax {data['machine']['jax_version']}, {', '.join(data['machine']['devices'])}).
Every number below is in `report.json`; `python -m benchmarks.report --from-json report.json` redraws it.

Each algorithm trains its default preset (networks {', '.join(sorted({str(tuple(r['config']['actor_widths'])) for r in data['algorithms'].values()}))}; see docs/algorithms.md) with seeds {s['seeds']} vmapped in one program
(budget {s['budget_minutes']} min per algorithm{'; stopped by the budget: ' + ', '.join(budget_notes) if budget_notes else ''}).
Evaluations are deterministic (the policy's mean action). "1000 tasks" are fresh tasks from task seed
{s['tasks1000_seed']}, "100 tasks" from task seed {s['tasks100_seed']}; every algorithm and seed meets the same tasks.
Rates and means are averaged over seeds. The paper's numbers (in brackets) are read off its figures
(one env, 1.2 M steps, friction 0.6 in its text but 0.18 in its code; see REFERENCE.md).

## Results

{table}

![results table]({figures['table']})

Energy: the paper counts one unit per control step (the computation of one decision), so its
energy per task is the control-step count. The compute energy is an estimate, not a measurement:
decision FLOPs x control steps x {s['joules_per_flop']:.1e} J/FLOP (an embedded board of the Raspberry Pi 4
class: ~13 GFLOP/s float32 at ~4 W). The decision time is measured here: one NumPy decision of the
exported policy on one observation, times the mean control steps.

## Learning curves

![return]({figures['return']})

![task time]({figures['task_time']})

## Control rate through an episode (four example tasks, like the paper's Figure 4)

![control rate]({figures['control_rate']})

## Control steps per task over the same 100 tasks (like the paper's Figure 5)

![control steps]({figures['control_steps']})

## Time to solve: wall-clock seconds from start until the evaluation success first reached 90% / 95%

Ours: mean success over the seeds (all seeds train together, so this is the time for all of them);
"seed 0 to 95%" is seed 0's own evaluation, the one to compare with Brax's single seed.
Brax: one seed, its own evaluator (deterministic, {'16' if s['tiny'] else '1000'} envs, always 500 steps).
A time can only be as fine as the evaluations: the first one comes after compilation and one
chunk of training, the next ones at the interval shown (ours evaluate every `eval_every` env
steps of the preset, Brax a fixed number of times per run).

{_time_to_table(data)}

## Peers on the same env and machine

Env steps/s and gradient updates/s over each whole training run (evaluations and compilation
included; ours counts all seeds). Brax's trainers use our default preset's settings where they have
one; its auto-reset restarts an env on the task it first drew, ours draws a fresh task.
The single-env Python loop steps one env at a time from Python with a jitted step (the authors'
way); its updates/s (*) is one jitted paper-preset (256, 256) SAC update at a time, and its time to
95% is an estimate: our SEAC's env steps to 95% at the loop's step rate, plus our updates-per-step
ratio of updates at the loop's update rate.

{_peer_table(data)}

## Throughput (`benchmarks/env_throughput.py`, `benchmarks/train_throughput.py`)

{_throughput_tables(data)}
"""
    path = os.path.join(out_dir, "report.md")
    with open(path, "w") as f:
        f.write(md)
    return path


def render(data: dict, out_dir: str) -> dict[str, str]:
    """Figures, report.md and report.json into ``out_dir``; returns the figure files."""
    from benchmarks.report_figures import draw_all

    os.makedirs(out_dir, exist_ok=True)
    figures = draw_all(data, out_dir)
    write_markdown(data, out_dir, figures)
    with open(os.path.join(out_dir, "report.json"), "w") as f:
        json.dump(data, f)
    return figures


def main(argv=None) -> int:
    """CLI entry point."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=None, help="report directory (default reports/<date>, or beside --from-json)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per algorithm, vmapped (default 2)")
    parser.add_argument("--budget-minutes", type=float, default=10.0,
                        help="wall-clock cap per algorithm's training (all seeds); a run that reaches it stops at "
                        "its next evaluation (default 10: the default presets finish well inside it)")
    parser.add_argument("--peer-budget-minutes", type=float, default=4.0,
                        help="wall-clock cap per Brax trainer run (default 4)")
    parser.add_argument("--tiny", action="store_true", help="a few thousand steps per algorithm (smoke test)")
    parser.add_argument("--from-json", default=None, help="redraw a report from its report.json, no training")
    parser.add_argument("--resume", action="store_true",
                        help="go on from the stages a killed run left in --out/partial.json (same flags)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds={args.seeds} must be >= 1")
    if not (args.budget_minutes > 0 and args.peer_budget_minutes > 0):
        parser.error("--budget-minutes and --peer-budget-minutes must be > 0")
    if args.from_json:
        with open(args.from_json) as f:
            data = json.load(f)
        out = args.out or os.path.dirname(os.path.abspath(args.from_json))
        render(data, out)
        print(f"redrew {out}/report.md from {args.from_json}")
        return 0
    args.out = args.out or os.path.join("reports", time.strftime("%Y-%m-%d"))
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - start:7.0f} s] {text}", flush=True)

    data = collect(args, say)
    render(data, args.out)
    say(f"wrote {args.out}/report.md, report.json and figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
