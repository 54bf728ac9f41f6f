"""The report's five figures: report.json's data (alone, so they can be redrawn without
training) handed to ``seac_jax.plot``, saved as PNGs."""

from __future__ import annotations

import os

from benchmarks.report.labels import LABELS, PEER_ALGOS, task_counts
from benchmarks.report.tables import main_table
from seac_jax import plot

COLORS = {"seac": "#d62728", "sac": "#1f77b4", "eppo": "#ff7f0e", "ppo": "#2ca02c"}
PEER_LABELS = {
    "brax_sac_5hz": "Brax SAC (5 Hz)",
    "brax_sac_elastic": "Brax SAC, elastic",
    "brax_ppo_5hz": "Brax PPO (5 Hz)",
    "brax_ppo_elastic": "Brax PPO, elastic",
}
STEPS_SHOWN = 30  # control steps above this (time-outs: 500) are counted, not drawn


def _learning(data: dict, out_dir: str, metric: str, name: str) -> str:
    curves, styles = {}, {}
    for algo, run in data["algorithms"].items():
        label = f"{LABELS[algo]} (ours, {len(run['seeds'])} seeds)"
        curves[label], styles[label] = run["curve"], {"color": COLORS[algo], "ls": "-", "lw": 2}
    for peer, run in data.get("peers", {}).items():
        label = PEER_LABELS[peer]
        curves[label] = run["curve"]
        styles[label] = {"color": COLORS[PEER_ALGOS[peer]], "ls": "--", "lw": 1.2, "band": False}
    returns = metric == "mean_return"
    fig = plot.learning_curves_zoomed(
        curves, metric, (80.0, 100.0) if returns else (0.8, 1.6), styles=styles,
        y_scale=("symlog", {"linthresh": 100}) if returns else "log",
        suptitle=f"{plot.axis_label(metric)} vs env steps (band: min-max over seeds; dashed: Brax's trainers, 1 seed)",
        legend={"fontsize": 8, "loc": "lower right" if returns else "upper right"},
    )
    return _save(fig, out_dir, name)


def _control_rate(data: dict, out_dir: str) -> str:
    shown = [a for a in ("seac", "sac", "eppo") if a in data["algorithms"]]
    count = len(data["algorithms"][shown[0]]["traces"])
    per_task = [{LABELS[a]: data["algorithms"][a]["traces"][i] for a in shown} for i in range(count)]
    fig = plot.episodes(per_task, styles={LABELS[a]: {"color": COLORS[a]} for a in shown},
                        suptitle="Path in the world and duration of each control step (deterministic policies, seed 0)")
    return _save(fig, out_dir, "control_rate.png")


def _control_steps(data: dict, out_dir: str) -> str:
    runs = data["algorithms"]
    n_seeds = len(next(iter(runs.values()))["seeds"])
    pooled = f"{n_seeds} seeds pooled" if n_seeds > 1 else "1 seed"
    ax = plot.control_steps(
        {LABELS[a]: run["tasks100"]["control_steps"] for a, run in runs.items()},
        colors={LABELS[a]: COLORS[a] for a in runs}, shown_max=STEPS_SHOWN,
        title=f"Control steps over the same {task_counts(data)[0]} tasks ({pooled}; jittered points; 500 = time-out)",
    )
    return _save(ax.figure, out_dir, "control_steps.png", tight_bbox=True)


def _table(data: dict, out_dir: str) -> str:
    rows = main_table(data)
    labels = [
        ("success", lambda r: f"{100 * r['success_rate']:.1f}%"),
        ("crash / time-out", lambda r: f"{100 * r['crash_rate']:.1f}% / {100 * r['timeout_rate']:.1f}%"),
        ("mean return (paper)", lambda r: f"{r['mean_return']:.1f} ({r['paper_return'] if r['paper_return'] is not None else '-'})"),
        ("median / mean control steps (paper median)",
         lambda r: f"{r['median_control_steps']:.0f} / {r['mean_control_steps']:.2f} ({r['paper_median_steps'] if r['paper_median_steps'] is not None else '-'})"),
        ("mean task time", lambda r: f"{r['mean_task_time']:.3f} s"),
        ("policy file bytes (paper: (256, 256) model, KB)", lambda r: f"{r['model_bytes']:,} ({r['paper_model_kb'] if r['paper_model_kb'] else '-'})"),
        ("decision FLOPs", lambda r: f"{r['decision_flops']:,}"),
        ("train wall time", lambda r: f"{r['train_wall_s']:.0f} s"),
    ]
    ax = plot.table(
        [[fn(r) for r in rows] for _, fn in labels], [name for name, _ in labels], [LABELS[r["algo"]] for r in rows],
        title=f"Results on {task_counts(data)[1]} fresh tasks (mean over seeds); paper's values in brackets",
    )
    return _save(ax.figure, out_dir, "results_table.png")


def _save(fig, out_dir: str, name: str, tight_bbox: bool = False) -> str:
    plot.save(fig, os.path.join(out_dir, name), dpi=110, tight_bbox=tight_bbox)
    return name


def draw_all(data: dict, out_dir: str) -> dict[str, str]:
    """Write every figure into ``out_dir``; returns figure name -> file name."""
    import matplotlib

    matplotlib.use("Agg")  # files only; no display needed
    return {
        "return": _learning(data, out_dir, "mean_return", "return.png"),
        "task_time": _learning(data, out_dir, "mean_task_time", "task_time.png"),
        "control_rate": _control_rate(data, out_dir),
        "control_steps": _control_steps(data, out_dir),
        "table": _table(data, out_dir),
    }
