"""The report's five figures, drawn from report.json's data alone (so they can be redrawn without training)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.report.labels import LABELS, PEER_ALGOS, task_counts  # noqa: E402
from benchmarks.report.tables import main_table  # noqa: E402

COLORS = {"seac": "#d62728", "sac": "#1f77b4", "eppo": "#ff7f0e", "ppo": "#2ca02c"}
PEER_LABELS = {
    "brax_sac_5hz": "Brax SAC (5 Hz)",
    "brax_sac_elastic": "Brax SAC, elastic",
    "brax_ppo_5hz": "Brax PPO (5 Hz)",
    "brax_ppo_elastic": "Brax PPO, elastic",
}
STEPS_SHOWN = 30  # control steps above this (time-outs: 500) are counted, not drawn


def _curve(run: dict, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    steps = np.array([p["env_steps"] for p in run["curve"]], np.float64)
    values = np.array([np.atleast_1d(p[name]) for p in run["curve"]], np.float64)
    if values.size == 0:
        return steps, values, values, values
    return steps, values.mean(axis=1), values.min(axis=1), values.max(axis=1)


def _save(fig, out_dir: str, name: str) -> str:
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, name), dpi=110)
    plt.close(fig)
    return name


def _learning(data: dict, out_dir: str, metric: str, ylabel: str, name: str, log_y: bool) -> str:
    window = (80.0, 100.0) if metric == "mean_return" else (0.8, 1.6)
    lines = []  # (x, mean, lo, hi, color, style, label, band)
    for algo, run in data["algorithms"].items():
        x, mean, lo, hi = _curve(run, metric)
        lines.append((x, mean, lo, hi, COLORS[algo], "-", f"{LABELS[algo]} (ours, {len(run['seeds'])} seeds)", True))
    for peer, run in data.get("peers", {}).items():
        algo, label = PEER_ALGOS[peer], PEER_LABELS[peer]
        x, mean, lo, hi = _curve(run, metric)
        lines.append((x, mean, lo, hi, COLORS[algo], "--", label, False))
    # A log x axis cannot show step 0 (Brax evaluates before training): those points are left
    # out, and each panel starts just before its first drawn point.
    lines = [(x[x > 0], m[x > 0], lo[x > 0], hi[x > 0], *rest) for x, m, lo, hi, *rest in lines if x.size]
    lines = [line for line in lines if line[0].size and np.isfinite(line[1]).any()]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    for ax, zoom in zip(axes, (False, True)):
        firsts = []
        for x, mean, lo, hi, color, style, label, band in lines:
            ax.plot(x, mean, color=color, ls=style, lw=2 if band else 1.2, label=label)
            if band:
                ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
            inside = (mean >= window[0]) & (mean <= window[1]) if zoom else np.ones(x.size, bool)
            if inside.any():
                firsts.append(x[inside][0])
        ax.set_xscale("log")
        if firsts:
            ax.set_xlim(left=0.6 * min(firsts))
        ax.set_xlabel("env steps (per seed)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
        if zoom:
            ax.set_ylim(*window)
            ax.set_title(f"zoom on the converged {ylabel.split('(')[0].replace('average ', '').strip()}s")
        else:
            ax.set_title("all evaluations")
            if metric == "mean_return":
                ax.set_yscale("symlog", linthresh=100)
            elif log_y:
                ax.set_yscale("log")
    fig.suptitle(f"{ylabel} vs env steps (band: min-max over seeds; dashed: Brax's trainers, 1 seed)")
    axes[0].legend(fontsize=8, loc="lower right" if metric == "mean_return" else "upper right")
    return _save(fig, out_dir, name)


def _control_rate(data: dict, out_dir: str) -> str:
    shown = [a for a in ("seac", "sac", "eppo") if a in data["algorithms"]]
    tasks = data["algorithms"][shown[0]]["traces"]
    n = len(tasks)
    fig, axes = plt.subplots(2, n, figsize=(3.4 * n, 6.4), gridspec_kw={"height_ratios": [3, 2]})
    axes = np.asarray(axes).reshape(2, n)
    for i in range(n):
        world, bars = axes[0, i], axes[1, i]
        task = tasks[i]
        world.add_patch(plt.Circle(task["obstacle"], 0.05, color="k", alpha=0.8, label="obstacle"))
        world.add_patch(plt.Circle(task["goal"], 0.05, color="gold", alpha=0.9, label="goal"))
        world.plot(*task["start"], "s", color="gray", ms=6, label="start")
        width = 0.8 / len(shown)
        for j, algo in enumerate(shown):
            trace = data["algorithms"][algo]["traces"][i]
            path = np.array([trace["start"]] + trace["positions"])
            world.plot(path[:, 0], path[:, 1], "-o", color=COLORS[algo], ms=3.5, lw=1.4,
                       label=f"{LABELS[algo]}: {len(trace['durations'])} steps")
            d = np.array(trace["durations"])
            bars.bar(np.arange(1, len(d) + 1) + (j - (len(shown) - 1) / 2) * width, d, width=width,
                     color=COLORS[algo], label=LABELS[algo])
        world.set_xlim(-1, 1)
        world.set_ylim(-1, 1)
        world.set_aspect("equal")
        world.set_title(f"task {i + 1}")
        world.legend(fontsize=6.5, loc="best")
        bars.set_xlabel("control step")
        bars.set_ylabel("duration of the step (s)")
        bars.set_ylim(0, 1.05)
        bars.grid(alpha=0.3, axis="y")
        if i == 0:
            bars.legend(fontsize=7)
    fig.suptitle("Path in the world and duration of each control step (deterministic policies, seed 0)")
    return _save(fig, out_dir, "control_rate.png")


def _control_steps(data: dict, out_dir: str) -> str:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    rng = np.random.default_rng(0)
    names, hidden = [], []
    for k, (algo, run) in enumerate(data["algorithms"].items()):
        steps = np.asarray(run["tasks100"]["control_steps"], np.float64).ravel()
        names.append(LABELS[algo])
        shown = steps[steps <= STEPS_SHOWN]
        hidden.append(int((steps > STEPS_SHOWN).sum()))
        ax.boxplot(shown, positions=[k], widths=0.5, showfliers=False,
                   medianprops={"color": "k", "lw": 2})
        ax.scatter(k + rng.uniform(-0.18, 0.18, shown.size), shown + rng.uniform(-0.12, 0.12, shown.size),
                   s=9, alpha=0.45, color=COLORS[algo])
        ax.text(k, -0.08, f"median {np.median(steps):.0f}, mean {steps.mean():.2f}"
                + (f"\n{hidden[-1]} task{'s' if hidden[-1] > 1 else ''} > {STEPS_SHOWN} not drawn (max {steps.max():.0f})"
                   if hidden[-1] else ""),
                ha="center", va="top", fontsize=8, transform=ax.get_xaxis_transform())
    ax.set_xticks(range(len(names)), names)
    ax.set_ylabel("control steps per task (= energy, paper's count)")
    n_seeds = len(next(iter(data["algorithms"].values()))["seeds"])
    pooled = f"{n_seeds} seeds pooled" if n_seeds > 1 else "1 seed"
    ax.set_title(f"Control steps over the same {task_counts(data)[0]} tasks ({pooled}; jittered points; 500 = time-out)")
    ax.grid(alpha=0.3, axis="y")
    ax.set_ylim(0, None)
    fig.subplots_adjust(bottom=0.2)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "control_steps.png"), dpi=110, bbox_inches="tight")
    plt.close(fig)
    return "control_steps.png"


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
    cells = [[fn(r) for r in rows] for _, fn in labels]
    fig, ax = plt.subplots(figsize=(11, 3.6))
    ax.axis("off")
    table = ax.table(cellText=cells, rowLabels=[name for name, _ in labels],
                     colLabels=[LABELS[r["algo"]] for r in rows], loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.scale(1, 1.5)
    ax.set_title(f"Results on {task_counts(data)[1]} fresh tasks (mean over seeds); paper's values in brackets", pad=12)
    return _save(fig, out_dir, "results_table.png")


def draw_all(data: dict, out_dir: str) -> dict[str, str]:
    """Write every figure into ``out_dir``; returns figure name -> file name."""
    return {
        "return": _learning(data, out_dir, "mean_return", "average return", "return.png", log_y=False),
        "task_time": _learning(data, out_dir, "mean_task_time", "average task time (s)", "task_time.png", log_y=True),
        "control_rate": _control_rate(data, out_dir),
        "control_steps": _control_steps(data, out_dir),
        "table": _table(data, out_dir),
    }
