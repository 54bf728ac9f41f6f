"""Train SEAC, SAC, PPO or elastic PPO from the command line or from Python.

    python -m seac_jax.train --algo {seac,sac,ppo,eppo} --num-envs 1024 [--total-steps N]
        [--seed S] [--run-dir DIR] [--preset paper|default] [--<any config field> V]

``--algo seac`` and ``eppo`` run on the elastic env (the policy chooses each duration);
``sac`` and ``ppo`` on the paper's fixed 5 Hz env. ``--help`` after ``--algo X`` lists
that algorithm's fields.

Writes into the run dir: ``config.json``, ``metrics.jsonl`` (one line per log interval),
``final_eval.json`` (1000 fresh tasks, deterministic actions), ``policy.npz`` (the exported
policy) and ``checkpoints/`` (orbax; the whole run, every ``--checkpoint-every`` env steps,
at the end and on Ctrl-C/SIGTERM; the newest ``--keep`` are kept).

    python -m seac_jax.train --run-dir DIR --resume [--total-steps N]

continues a run from its newest good checkpoint, bit-identical on CPU to the run never
interrupted; a dir that holds a run is never trained over without ``--resume`` or
``--overwrite``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence

import jax
import numpy as np

from seac_jax.checkpoint import IncompatibleCheckpointError, RunCheckpointer
from seac_jax.configs import ALGOS, OFF_POLICY, PPOConfig, TrainConfig, config_class, preset
from seac_jax.ppo import make_ppo
from seac_jax.rollout import summarize
from seac_jax.sac import make_sac

Config = TrainConfig | PPOConfig

FINAL_EVAL_EPISODES = 1000
# The final evaluation uses its own key stream, apart from training and periodic evals.
FINAL_EVAL_SEED_OFFSET = 1_000_003
# Checkpoints go to <run dir>/checkpoints; by default one about every million env steps
# (~30 s of the default SEAC run) and the newest three are kept.
CHECKPOINT_DIR = "checkpoints"
DEFAULT_CHECKPOINT_EVERY = 1_048_576
DEFAULT_KEEP = 3
# What a run writes into its dir (removed by --overwrite; their presence means "a run is here").
RUN_FILES = ("config.json", "metrics.jsonl", "final_eval.json", "policy.npz")


class NonFiniteLossError(RuntimeError):
    """Training produced a NaN or infinite loss; the state holds the last good update."""


def make_algorithm(config: Config):
    """The trainer for a config: SAC for seac/sac, PPO for ppo/eppo."""
    return make_sac(config) if config.algo in OFF_POLICY else make_ppo(config)


def steps_per_iteration(config: Config) -> int:
    """Transitions one training iteration collects."""
    return config.num_envs if config.algo in OFF_POLICY else config.rollout_size


def iteration_plan(config: Config) -> tuple[int, int]:
    """(iterations per chunk between evaluations, total iterations after warm-up)."""
    per_iter = steps_per_iteration(config)
    chunk_iters = max(1, config.eval_every // per_iter)
    warmup_iters = -(-getattr(config, "warmup_steps", 0) // config.num_envs)
    # Whole chunks only, so every chunk reuses one compiled program (rounded up: a run
    # trains at least total_steps).
    total_iters = max(0, -(-(config.total_steps - warmup_iters * config.num_envs) // per_iter))
    return chunk_iters, -(-total_iters // chunk_iters) * chunk_iters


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
    """The --algo value, found before the full parser is built: the flag, else (with
    --resume) the algorithm of the run being resumed, else seac."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--algo", default=None)
    pre.add_argument("--run-dir", default=None)
    pre.add_argument("--resume", action="store_true")
    known, _ = pre.parse_known_args(argv)
    if known.algo is None and known.resume and known.run_dir is not None:
        try:
            return read_run_config(known.run_dir).get("algo", "seac")
        except (OSError, ValueError):
            pass  # main reports the missing or unreadable config
    return known.algo or "seac"


def read_run_config(run_dir: str) -> dict:
    """The config.json of a run dir, as a dict."""
    with open(os.path.join(run_dir, "config.json")) as f:
        return json.load(f)


def config_from_json(values: dict) -> Config:
    """A config from its JSON form (lists become the tuples they were)."""
    cls = config_class(values["algo"])
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown config fields {unknown} for algo={values['algo']!r}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def holds_run(run_dir: str) -> bool:
    """Whether a directory already holds (part of) a training run."""
    return any(os.path.exists(os.path.join(run_dir, name)) for name in RUN_FILES + (CHECKPOINT_DIR,))


def clear_run(run_dir: str) -> None:
    """Remove what a run wrote into its dir (and nothing else)."""
    for name in RUN_FILES:
        path = os.path.join(run_dir, name)
        if os.path.exists(path):
            os.remove(path)
    shutil.rmtree(os.path.join(run_dir, CHECKPOINT_DIR), ignore_errors=True)


def build_parser(algo: str = "seac") -> argparse.ArgumentParser:
    """The CLI: every field of the algorithm's config as --kebab-case, plus preset and run dir."""
    parser = argparse.ArgumentParser(
        prog="python -m seac_jax.train", description="Train SEAC / SAC (off-policy) or PPO / elastic PPO."
    )
    parser.add_argument("--preset", choices=["default", "paper"], default="default", help="base values for every field")
    parser.add_argument("--run-dir", default=None, help="where config.json, metrics.jsonl, final_eval.json go (default runs/<algo>-<seed>)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--resume", action="store_true",
        help="continue the run in --run-dir from its newest good checkpoint (its config.json gives "
        "every value not set by a flag; --preset is ignored)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace a run already in --run-dir")
    parser.add_argument(
        "--checkpoint-every", type=int, default=DEFAULT_CHECKPOINT_EVERY,
        help=f"save a checkpoint at the first evaluation after every this many env steps; 0: only at "
        f"the end and on Ctrl-C (default {DEFAULT_CHECKPOINT_EVERY})",
    )
    parser.add_argument("--keep", type=int, default=DEFAULT_KEEP, help=f"checkpoints kept (default {DEFAULT_KEEP})")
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


def _overrides(args: argparse.Namespace, cls) -> dict:
    """The config fields set by flags."""
    return {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(cls)
        if f.name != "algo" and getattr(args, f.name, None) is not None
    }


def config_from_args(args: argparse.Namespace, base: dict | None = None) -> Config:
    """Preset values (or a stored config's, when resuming) overridden by the flags given."""
    if base is not None:
        if args.algo is not None and args.algo != base["algo"]:
            raise ValueError(
                f"--algo {args.algo} but the run being resumed is {base['algo']}; resume it with its "
                "own algorithm or train in another run dir"
            )
        stored = config_from_json(base)
        return dataclasses.replace(stored, **_overrides(args, type(stored)))
    algo = args.algo or "seac"
    return preset(args.preset, algo, **_overrides(args, config_class(algo)))


def _jsonable(metrics) -> dict[str, float]:
    return {k: float(np.asarray(v)) for k, v in metrics._asdict().items()}


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM stopped the run at a chunk boundary (after saving a checkpoint
    when the run has a directory)."""

    def __init__(self, state, history: list[dict], checkpoint_dir: str | None):
        self.state = state
        self.history = history
        self.checkpoint_dir = checkpoint_dir
        super().__init__(f"interrupted at env step {int(state.env_steps)}")


@contextlib.contextmanager
def _stop_requests():
    """The first SIGINT/SIGTERM asks the loop to stop at the next chunk boundary (so a
    checkpoint can be saved); a second one interrupts at once."""
    requested: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield requested  # signal handlers can only be installed from the main thread
        return

    def handler(signum, frame):
        if requested:
            raise KeyboardInterrupt
        requested.append(signum)
        print(
            f"\n{signal.Signals(signum).name}: stopping after the current chunk to save a checkpoint "
            "(send it again to stop at once)",
            file=sys.stderr,
        )

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield requested
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _json_config(config: Config) -> dict:
    """The config as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(config.to_json()))


def config_changes(stored: dict, config: Config) -> list[str]:
    """'field: old -> new' for every field that differs from a stored config."""
    new = _json_config(config)
    return [f"{k}: {stored.get(k)!r} -> {new[k]!r}" for k in new if stored.get(k) != new[k]]


def state_template(config: Config):
    """The abstract shape of a run's checkpoint payload (nothing is computed or compiled)."""
    algo = make_algorithm(config)
    key = jax.random.key(config.seed)
    hp = config.hyperparams()
    return jax.eval_shape(
        lambda k: {"train_state": algo.warmup(algo.init(k, hp)), "eval_key": k}, key
    )


def load_checkpoint(run_dir: str, config: Config | None = None, report: Callable[[str], None] = print):
    """The newest good checkpoint of a run dir: (config, train state, checkpoint metadata).

    Raises FileNotFoundError when the run dir has no good checkpoint.
    """
    if config is None:
        config = config_from_json(read_run_config(run_dir))
    checkpointer = RunCheckpointer(os.path.join(run_dir, CHECKPOINT_DIR))
    try:
        restored = checkpointer.restore_latest(state_template(config), report=report)
    finally:
        checkpointer.close()
    if restored is None:
        raise FileNotFoundError(f"no good checkpoint in {os.path.join(run_dir, CHECKPOINT_DIR)}")
    return config, restored.payload["train_state"], restored.meta


def train(
    config: Config,
    run_dir: str | None = None,
    progress: bool = False,
    log: Callable[[dict], None] | None = None,
    checkpoint_every: int | None = DEFAULT_CHECKPOINT_EVERY,
    keep: int = DEFAULT_KEEP,
    resume: bool = False,
    report: Callable[[str], None] | None = None,
    overwrite: bool = False,
):
    """Train one agent; returns the final train state and the logged metrics.

    Each log line has env_steps, updates, wall_time (s since start, compilation included,
    summed over resumed sessions), the mean losses and alpha of the interval, and the
    evaluation of that moment. With a ``run_dir``, a checkpoint of the whole run is saved
    at the first chunk boundary after every ``checkpoint_every`` env steps (0: only at the
    end), at the end, and when SIGINT/SIGTERM stops the run (``TrainingInterrupted``);
    ``None`` saves none. ``resume`` continues from the newest good checkpoint in
    ``run_dir`` and ends bit-identical to a run never interrupted. A ``run_dir`` that
    already holds a run raises FileExistsError unless ``resume`` or ``overwrite``.
    """
    config.validate()
    if run_dir is not None and not resume and holds_run(run_dir):
        if not overwrite:
            raise FileExistsError(f"{run_dir} already holds a run; pass resume=True or overwrite=True")
        clear_run(run_dir)
    if checkpoint_every is not None and (not isinstance(checkpoint_every, int) or checkpoint_every < 0):
        raise ValueError(f"checkpoint_every={checkpoint_every!r} must be an integer >= 0 or None")
    report = report or (lambda text: print(text, file=sys.stderr))
    start = time.perf_counter()
    algo = make_algorithm(config)
    hp = config.hyperparams()
    per_iter = steps_per_iteration(config)
    chunk_iters, total_iters = iteration_plan(config)

    init = jax.jit(algo.init)
    warmup = jax.jit(algo.warmup, donate_argnums=0)
    run_chunk = jax.jit(algo.train_iterations, static_argnums=2, donate_argnums=0)
    evaluate = jax.jit(algo.evaluate)

    checkpointer = None
    if run_dir is not None and checkpoint_every is not None:
        checkpointer = RunCheckpointer(os.path.join(run_dir, CHECKPOINT_DIR), keep=keep)
    elif resume:
        raise ValueError("resume=True needs a run_dir and checkpoints (checkpoint_every not None)")

    key = jax.random.key(config.seed)
    train_key, eval_key = jax.random.split(key)
    restored = None
    try:
        if resume:
            restored = _restore_for(config, checkpointer, report)
        if restored is not None:
            payload, meta = restored.payload, restored.meta
            state, eval_key = payload["train_state"], payload["eval_key"]
            done_iters = int(meta["done_iters"])
            history: list[dict] = list(meta["history"])
            start -= float(meta["wall_time"])
            report(f"resumed from {restored.path} (env step {int(state.env_steps)})")
        else:
            if resume:
                report(f"no checkpoint to resume in {run_dir}; starting from the beginning")
            state = warmup(init(train_key, hp))
            done_iters = 0
            history = []
    except BaseException:
        if checkpointer is not None:
            checkpointer.close()
        raise

    metrics_file = None
    if run_dir is not None:
        os.makedirs(run_dir, exist_ok=True)
        with open(os.path.join(run_dir, "config.json"), "w") as f:
            json.dump(config.to_json(), f, indent=2)
        # Rewritten from the checkpoint: lines a killed run logged after it are dropped.
        metrics_file = open(os.path.join(run_dir, "metrics.jsonl"), "w")
        for line in history:
            metrics_file.write(json.dumps(line) + "\n")
        metrics_file.flush()

    def save():
        checkpointer.save(
            int(state.env_steps),
            {"train_state": state, "eval_key": eval_key},
            {
                "config": config.to_json(),
                "done_iters": done_iters,
                "history": history,
                "wall_time": time.perf_counter() - start,
            },
        )
        return int(state.env_steps)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.total_steps, unit="step", unit_scale=True, dynamic_ncols=True)
        bar.n = min(int(state.env_steps), config.total_steps)
    saved_at = restored.step if restored is not None else None
    try:
        with _stop_requests() as stop:
            while done_iters < total_iters:
                n = chunk_iters
                updates_before = int(state.updates)
                steps_before = int(state.env_steps)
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
                if checkpointer is not None and checkpoint_every and (
                    line["env_steps"] // checkpoint_every > steps_before // checkpoint_every
                ):
                    saved_at = save()
                if stop and done_iters < total_iters:
                    if checkpointer is not None and saved_at != int(state.env_steps):
                        saved_at = save()
                    raise TrainingInterrupted(
                        state, history, checkpointer.directory if checkpointer is not None else None
                    )
        if checkpointer is not None and saved_at != int(state.env_steps):
            save()
    finally:
        if bar is not None:
            bar.close()
        if metrics_file is not None:
            metrics_file.close()
        if checkpointer is not None:
            checkpointer.close()  # async writes finish before anything else happens
    return state, history


def _restore_for(config: Config, checkpointer: RunCheckpointer, report: Callable[[str], None]):
    """The newest good checkpoint, refused (IncompatibleCheckpointError) if it holds
    another algorithm or another state shape than ``config``."""
    steps = checkpointer.steps()
    if not steps:
        return None
    try:
        stored = checkpointer.read_meta(steps[-1])["config"]
    except Exception:  # a corrupt newest step: restore_latest reports it and goes back
        stored = None
    if stored is not None and stored.get("algo") != config.algo:
        raise IncompatibleCheckpointError(
            f"the checkpoint holds a {stored.get('algo')} run, not {config.algo}; "
            "resume it with its own algorithm or train in another run dir"
        )
    try:
        restored = checkpointer.restore_latest(state_template(config), report=report)
    except IncompatibleCheckpointError as err:
        changes = config_changes(stored, config) if stored is not None else []
        raise IncompatibleCheckpointError(
            f"{err}\nthe config changes the state's shapes"
            + (": " + "; ".join(changes) if changes else "")
            + "\nresume with the run's own values or train in another run dir"
        ) from None
    if restored is not None:
        changes = config_changes(restored.meta["config"], config)
        if changes:
            report(
                "note: resuming with changed fields (" + "; ".join(changes) + "); the run will not be "
                "identical to one that was never interrupted"
            )
    return restored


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
    """CLI entry point; returns the exit status (0 done, 1 non-finite loss, 2 bad input,
    130 stopped by Ctrl-C/SIGTERM after saving a checkpoint)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_algo_of(argv))
    args = parser.parse_args(argv)
    if args.resume and args.overwrite:
        parser.error("--resume and --overwrite exclude each other")
    if args.checkpoint_every < 0:
        parser.error(f"--checkpoint-every={args.checkpoint_every} must be >= 0 (0: only at the end)")
    if args.keep < 1:
        parser.error(f"--keep={args.keep} must be >= 1")
    try:
        if args.resume:
            run_dir = args.run_dir or os.path.join("runs", f"{args.algo or 'seac'}-{args.seed or 0}")
            try:
                base = read_run_config(run_dir)
            except FileNotFoundError:
                parser.error(f"--resume: {run_dir} holds no run (no config.json)")
            except ValueError as err:
                parser.error(f"--resume: {run_dir}/config.json is unreadable: {err}")
            config = config_from_args(args, base)
        else:
            config = config_from_args(args)
        config.validate()
    except (ValueError, TypeError) as err:
        parser.error(str(err))  # exits with status 2, before any compilation
    if not args.resume:
        run_dir = args.run_dir or os.path.join("runs", f"{config.algo}-{config.seed}")
        if holds_run(run_dir) and not args.overwrite:
            parser.error(
                f"{run_dir} already holds a run; pass --resume to continue it, --overwrite to "
                "replace it, or another --run-dir"
            )
    try:
        state, history = train(
            config, run_dir=run_dir, progress=not args.no_progress,
            checkpoint_every=args.checkpoint_every, keep=args.keep, resume=args.resume,
            overwrite=args.overwrite,
        )
    except IncompatibleCheckpointError as err:
        print(f"error: cannot resume {run_dir}: {err}", file=sys.stderr)
        return 2
    except NonFiniteLossError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except TrainingInterrupted as err:
        print(
            f"stopped at env step {int(err.state.env_steps)}; checkpoint saved in {err.checkpoint_dir}\n"
            f"resume with: python -m seac_jax.train --run-dir {run_dir} --resume",
            file=sys.stderr,
        )
        return 130
    trained = time.perf_counter()
    result = final_evaluation(config, state, FINAL_EVAL_EPISODES)
    result.update(
        # Training (summed over resumed sessions, to its last evaluation) plus the final evaluation.
        wall_time=(history[-1]["wall_time"] if history else 0.0) + time.perf_counter() - trained,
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
    print(f"wrote {run_dir}/config.json, metrics.jsonl, final_eval.json, policy.npz, {CHECKPOINT_DIR}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
