"""Train SEAC, SAC, PPO or elastic PPO from the command line or from Python.

    python -m seac_jax.train --algo {seac,sac,ppo,eppo} --num-envs 1024 [--total-steps N]
        [--seed S] [--run-dir DIR] [--preset paper|default] [--<any config field> V]

``--algo seac`` and ``eppo`` run on the elastic env (the policy chooses each duration);
``sac`` and ``ppo`` on the paper's fixed 5 Hz env. ``--help`` after ``--algo X`` lists
that algorithm's fields.

Writes into the run dir: ``config.json``, ``metrics.jsonl`` (one line per log interval) and
``final_eval.json`` (1000 fresh tasks, deterministic actions).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence

import jax
import numpy as np

from seac_jax.configs import ALGOS, OFF_POLICY, PPOConfig, TrainConfig, config_class, preset
from seac_jax.ppo import make_ppo
from seac_jax.rollout import summarize
from seac_jax.sac import make_sac

Config = TrainConfig | PPOConfig

FINAL_EVAL_EPISODES = 1000
# The final evaluation uses its own key stream, apart from training and periodic evals.
FINAL_EVAL_SEED_OFFSET = 1_000_003


class NonFiniteLossError(RuntimeError):
    """Training produced a NaN or infinite loss; the state holds the last good update."""


def make_algorithm(config: Config):
    """The trainer for a config: SAC for seac/sac, PPO for ppo/eppo."""
    return make_sac(config) if config.algo in OFF_POLICY else make_ppo(config)


def steps_per_iteration(config: Config) -> int:
    """Transitions one training iteration collects."""
    return config.num_envs if config.algo in OFF_POLICY else config.rollout_size


def _field_docs(cls) -> dict[str, str]:
    """Field docstrings of a config dataclass, read from its source, for --help."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs


def _parse_widths(text: str) -> tuple[int, ...]:
    try:
        widths = tuple(int(w) for w in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(f"widths must be integers like '128,128', got {text!r}") from None
    return widths


def _parse_optional_float(text: str) -> float | None:
    return None if text.lower() == "none" else float(text)


def _algo_of(argv: Sequence[str]) -> str:
    """The --algo value (default seac), found before the full parser is built."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--algo", default="seac")
    known, _ = pre.parse_known_args(argv)
    return known.algo


def build_parser(algo: str = "seac") -> argparse.ArgumentParser:
    """The CLI: every field of the algorithm's config as --kebab-case, plus preset and run dir."""
    parser = argparse.ArgumentParser(
        prog="python -m seac_jax.train", description="Train SEAC / SAC (off-policy) or PPO / elastic PPO."
    )
    parser.add_argument("--preset", choices=["default", "paper"], default="default", help="base values for every field")
    parser.add_argument("--run-dir", default=None, help="where config.json, metrics.jsonl, final_eval.json go (default runs/<algo>-<seed>)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    cls = config_class(algo) if algo in ALGOS else TrainConfig
    docs = _field_docs(cls)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        help_text = docs.get(f.name, "")
        if f.name == "algo":
            parser.add_argument(flag, default=None, help=f"one of {', '.join(ALGOS)} (default seac)")
        elif f.type in ("int",):
            parser.add_argument(flag, type=int, default=None, help=help_text)
        elif f.type in ("float",):
            parser.add_argument(flag, type=float, default=None, help=help_text)
        elif f.type == "float | None":
            parser.add_argument(flag, type=_parse_optional_float, default=None, help=help_text)
        elif f.type == "bool":
            parser.add_argument(flag, type=lambda s: s.lower() in ("1", "true", "yes"), default=None, help=help_text + " (true/false)")
        elif f.type.startswith("tuple"):
            parser.add_argument(flag, type=_parse_widths, default=None, help=help_text + " (comma-separated)")
        else:  # pragma: no cover - a new field type must be wired here
            raise TypeError(f"no CLI parser for field {f.name}: {f.type}")
    return parser


def config_from_args(args: argparse.Namespace) -> Config:
    """Preset values overridden by the flags given."""
    algo = args.algo or "seac"
    cls = config_class(algo)
    overrides = {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(cls)
        if f.name != "algo" and getattr(args, f.name, None) is not None
    }
    return preset(args.preset, algo, **overrides)


def _jsonable(metrics) -> dict[str, float]:
    return {k: float(np.asarray(v)) for k, v in metrics._asdict().items()}


def train(
    config: Config,
    run_dir: str | None = None,
    progress: bool = False,
    log: Callable[[dict], None] | None = None,
):
    """Train one agent; returns the final train state and the logged metrics.

    Each log line has env_steps, updates, wall_time (s since start, compilation included),
    the mean losses and alpha of the interval, and the evaluation of that moment.
    """
    config.validate()
    start = time.perf_counter()
    algo = make_algorithm(config)
    hp = config.hyperparams()
    per_iter = steps_per_iteration(config)
    chunk_iters = max(1, config.eval_every // per_iter)
    warmup_iters = -(-getattr(config, "warmup_steps", 0) // config.num_envs)
    # Whole chunks only, so every chunk reuses one compiled program (rounded up: a run
    # trains at least total_steps).
    total_iters = max(0, -(-(config.total_steps - warmup_iters * config.num_envs) // per_iter))
    total_iters = -(-total_iters // chunk_iters) * chunk_iters

    init = jax.jit(algo.init)
    warmup = jax.jit(algo.warmup, donate_argnums=0)
    run_chunk = jax.jit(algo.train_iterations, static_argnums=2, donate_argnums=0)
    evaluate = jax.jit(algo.evaluate)

    if run_dir is not None:
        os.makedirs(run_dir, exist_ok=True)
        with open(os.path.join(run_dir, "config.json"), "w") as f:
            json.dump(config.to_json(), f, indent=2)
        metrics_file = open(os.path.join(run_dir, "metrics.jsonl"), "w")
    else:
        metrics_file = None

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.total_steps, unit="step", unit_scale=True, dynamic_ncols=True)

    key = jax.random.key(config.seed)
    train_key, eval_key = jax.random.split(key)
    state = warmup(init(train_key, hp))
    history: list[dict] = []
    done_iters = 0
    try:
        while done_iters < total_iters:
            n = chunk_iters
            updates_before = int(state.updates)
            t0 = time.perf_counter()
            state, metrics = run_chunk(state, hp, n)
            jax.block_until_ready(state)
            chunk_s = time.perf_counter() - t0
            done_iters += n
            if int(state.bad_update) >= 0:
                raise NonFiniteLossError(
                    f"non-finite loss at gradient update {int(state.bad_update)} "
                    f"(env steps <= {int(state.env_steps)}); the returned state is the last good one"
                )
            eval_key, k = jax.random.split(eval_key)
            evaluation = summarize(evaluate(state, k))
            line = {
                "env_steps": int(state.env_steps),
                "updates": int(state.updates),
                "wall_time": time.perf_counter() - start,
                "env_steps_per_s": n * per_iter / chunk_s,
                "updates_per_s": (int(state.updates) - updates_before) / chunk_s,
                **_jsonable(jax.tree.map(lambda x: x.mean(), metrics)),
                "eval": evaluation,
            }
            history.append(line)
            if metrics_file is not None:
                metrics_file.write(json.dumps(line) + "\n")
                metrics_file.flush()
            if log is not None:
                log(line)
            if bar is not None:
                bar.n = min(line["env_steps"], config.total_steps)
                bar.set_postfix(
                    upd_s=f"{line['updates_per_s']:.0f}",
                    success=f"{evaluation['success_rate']:.3f}",
                    steps=f"{evaluation['median_control_steps']:.0f}",
                    task_s=f"{evaluation['mean_task_time']:.2f}",
                )
                bar.refresh()
    finally:
        if bar is not None:
            bar.close()
        if metrics_file is not None:
            metrics_file.close()
    return state, history


def final_evaluation(config: Config, state, episodes: int = FINAL_EVAL_EPISODES) -> dict:
    """Deterministic evaluation on fresh tasks from a key used nowhere else.

    The key depends on the seed only, so runs of different algorithms with one seed are
    evaluated on the same tasks.
    """
    algo = make_algorithm(dataclasses.replace(config, eval_episodes=episodes))
    key = jax.random.key(config.seed + FINAL_EVAL_SEED_OFFSET)
    return summarize(jax.jit(algo.evaluate)(state, key))


def time_to(history: Sequence[dict], success: float) -> float | None:
    """Wall seconds from start until an evaluation first reached ``success``."""
    for line in history:
        if line["eval"]["success_rate"] >= success:
            return line["wall_time"]
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_algo_of(argv))
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
        config.validate()
    except (ValueError, TypeError) as err:
        parser.error(str(err))  # exits with status 2, before any compilation
    run_dir = args.run_dir or os.path.join("runs", f"{config.algo}-{config.seed}")
    start = time.perf_counter()
    try:
        state, history = train(config, run_dir=run_dir, progress=not args.no_progress)
    except NonFiniteLossError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    result = final_evaluation(config, state, FINAL_EVAL_EPISODES)
    result.update(
        wall_time=time.perf_counter() - start,
        time_to_95=time_to(history, 0.95),
        time_to_99=time_to(history, 0.99),
        env_steps=int(state.env_steps),
        updates=int(state.updates),
    )
    with open(os.path.join(run_dir, "final_eval.json"), "w") as f:
        json.dump(result, f, indent=2)
    from seac_jax.policy import export

    export(state, os.path.join(run_dir, "policy.npz"), make_algorithm(config).env.params)
    summary = ", ".join(
        f"{k}={v:.4g}" if isinstance(v, float) and math.isfinite(v) else f"{k}={v}" for k, v in result.items()
    )
    print(f"final evaluation ({FINAL_EVAL_EPISODES} fresh tasks): {summary}")
    print(f"wrote {run_dir}/config.json, metrics.jsonl, final_eval.json, policy.npz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
