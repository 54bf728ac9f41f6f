"""The training loop every entry point runs: compile once, run chunks of the step plan,
evaluate, log to sinks, checkpoint, stop on a signal, resume, and the final evaluation.

``train(config)`` trains one seed (or ``seeds=[...]`` and a ``sweep={field: values}``,
every seed x setting vmapped in one program) and returns ``(state, history)``; the CLI (``seac_jax.train``), the seed runner and the
benchmarks are thin layers over it.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Sequence

import jax
import numpy as np

from seac_jax import compilation_cache as cache
from seac_jax.checkpoint import CheckpointWriteError, RunCheckpointer
from seac_jax.configs import Config
from seac_jax.data_parallel import host_value, layout_problem, to_host
from seac_jax.distributed import is_primary
from seac_jax.learning_curve import reaches
from seac_jax.members import Members, Sweep
from seac_jax.plan import step_plan
from seac_jax.programs import programs_for, run_keys
from seac_jax.resume import restore_compatible
from seac_jax.run_claim import claim
from seac_jax.rollout import summarize
from seac_jax.run_dir import CHECKPOINT_DIR, METRICS_FILE, clear_run, holds_run, write_members, write_run_config
from seac_jax.sinks import Callback, MetricsFile, ProgressBar, Sink
from seac_jax.stopping import stop_requests

FINAL_EVAL_EPISODES = 1000
# The final evaluation uses its own key stream, apart from training and periodic evals.
FINAL_EVAL_SEED_OFFSET = 1_000_003
# One checkpoint about every million env steps (~30 s of the default SEAC run); three kept.
DEFAULT_CHECKPOINT_EVERY = 1_048_576
DEFAULT_KEEP = 3


class NonFiniteLossError(RuntimeError):
    """Training produced a NaN or infinite loss or parameter; the state holds the last good update."""


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM stopped the run at a chunk boundary (after saving a checkpoint
    when the run has a directory)."""

    def __init__(self, state, history: list[dict], checkpoint_dir: str | None):
        self.state = state
        self.history = history
        self.checkpoint_dir = checkpoint_dir
        super().__init__(f"interrupted at env step {history[-1]['env_steps'] if history else 0}")


class SavesFailed(RuntimeError):
    """Training stopped because checkpoints can no longer be written (the disk holds less
    than one needs, or the last one failed); ``state`` and ``history`` are the run's now, for
    writing what still fits (the policy first)."""

    def __init__(self, state, history: list[dict], error: CheckpointWriteError):
        self.state, self.history, self.error = state, history, error
        super().__init__(str(error))


def _per_seed(tree, vmapped: bool):
    """Host values: floats of one seed, or lists over the seeds."""
    return jax.tree.map(lambda x: host_value(x).tolist() if vmapped else float(host_value(x)), tree)


def _evaluation(metrics, vmapped: bool) -> dict:
    """The evaluation summary: numbers, or per-seed lists of them."""
    host = to_host(metrics)
    if not vmapped:
        return summarize(host)
    seeds = [summarize(jax.tree.map(lambda x, i=i: x[i], host)) for i in range(host.reached_goal.shape[0])]
    return {name: [s[name] for s in seeds] for name in seeds[0]}


def _first(x) -> int:
    """A counter of the state (seed 0's when vmapped)."""
    return int(host_value(x).reshape(-1)[0])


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
    seeds: Sequence[int] | None = None,
    sweep: Sweep | None = None,
    budget_s: float | None = None,
    until_success: float | None = None,
    sinks: Sequence[Sink] = (),
    compilation_cache: bool = True,
    devices: int = 1,
):
    """Train one agent (or one per seed in ``seeds`` and setting of ``sweep``, vmapped in one
    program: see ``seac_jax.members``); returns (final state, log lines).

    Each log line has env_steps, updates, wall_time (s since start, compilation included,
    summed over resumed sessions), the mean losses and alpha of the interval, and the
    evaluation of that moment (per-member lists with ``seeds`` or ``sweep``, members in
    ``Members.labels()`` order). With a ``run_dir``, a
    checkpoint of the whole run is saved at the first chunk boundary after every
    ``checkpoint_every`` env steps (0: only at the end), at the end, and when SIGINT/SIGTERM
    stops the run (``TrainingInterrupted``); ``None`` saves none. ``resume`` continues from
    the newest good checkpoint in ``run_dir`` and ends bit-identical to a run never
    interrupted. A ``run_dir`` that already holds a run raises FileExistsError unless
    ``resume`` or ``overwrite``. ``budget_s`` stops at the first evaluation after that many
    seconds (the history then ends before the plan's last env step), ``until_success`` at the
    first evaluation whose success rate (every member's) is at least that. Programs are loaded
    from and saved to JAX's persistent compilation cache (``seac_jax.compilation_cache``)
    unless ``compilation_cache`` is False. ``devices`` > 1 trains data-parallel over the
    first that many of ``jax.devices()`` (``seac_jax.data_parallel``).
    """
    config.validate()
    if until_success is not None and not 0.0 < until_success <= 1.0:
        raise ValueError(f"until_success={until_success!r} must be a success rate in (0, 1], or None")
    report = report or (lambda text: print(text, file=sys.stderr))
    claimed = claim(run_dir, report) if run_dir is not None and is_primary() else contextlib.nullcontext()
    with claimed:
        return _train(config, run_dir, progress, log, checkpoint_every, keep, resume, report, overwrite, seeds, sweep,
                      budget_s, until_success, sinks, compilation_cache, devices)


def _train(config, run_dir, progress, log, checkpoint_every, keep, resume, report, overwrite, seeds, sweep, budget_s,
           until_success, sinks, compilation_cache, devices):
    """``train``'s work, the run dir claimed."""
    if run_dir is not None and not resume and holds_run(run_dir):
        if not overwrite:
            raise FileExistsError(f"{run_dir} already holds a run; pass resume=True or overwrite=True")
        if is_primary():
            clear_run(run_dir)
    if checkpoint_every is not None and (not isinstance(checkpoint_every, int) or checkpoint_every < 0):
        raise ValueError(f"checkpoint_every={checkpoint_every!r} must be an integer >= 0 or None")
    if resume and (run_dir is None or checkpoint_every is None):
        raise ValueError("resume=True needs a run_dir and checkpoints (checkpoint_every not None)")
    start = time.perf_counter()
    vmapped = seeds is not None or bool(sweep)
    members = Members.of(config, seeds, sweep) if vmapped else None
    layout = members.member_seeds() if vmapped else config.seed
    if compilation_cache:
        cache.enable()
    problem = layout_problem(config.num_envs, devices, len(members) if vmapped else None)
    if problem is not None:
        raise ValueError(problem)
    programs = programs_for(config, members, devices)
    plan = step_plan(config)
    hp = programs.layout.replicate(members.hyperparams(config)[0] if vmapped else config.hyperparams())

    checkpointer = None
    if run_dir is not None and checkpoint_every is not None:
        checkpointer = RunCheckpointer(os.path.join(run_dir, CHECKPOINT_DIR), keep=keep)
    restored = None
    try:
        if resume:
            restored = restore_compatible(config, layout, checkpointer, report,
                                          members.to_json() if vmapped else None)
        if restored is not None:
            state, eval_key = programs.layout.state(restored.payload["train_state"]), restored.payload["eval_key"]
            done = int(restored.meta["done_iters"])
            history: list[dict] = list(restored.meta["history"])
            start -= float(restored.meta["wall_time"])
            report(f"resumed from {restored.path} (env step {_first(state.env_steps)})")
        else:
            if resume:
                report(f"no checkpoint to resume in {run_dir}; starting from the beginning")
            train_key, eval_key = run_keys(layout)
            state = programs.warmup(programs.init(programs.layout.replicate(train_key), hp), hp)
            done, history = 0, []
    except BaseException:
        if checkpointer is not None:
            checkpointer.close()
        raise

    primary = is_primary()  # with several processes, only process 0 writes files and shows progress
    if run_dir is not None and primary:
        write_run_config(run_dir, config)
        write_members(run_dir, members.to_json() if vmapped else None)
    sinks = list(sinks) if primary else []
    if run_dir is not None and primary:
        sinks.append(MetricsFile(os.path.join(run_dir, METRICS_FILE), members))
    if progress and primary:
        sinks.append(ProgressBar(config.total_steps))
    if log is not None:
        sinks.append(Callback(log))

    failures: list[CheckpointWriteError] = []

    def save() -> int | None:
        """Save the state; the step of the newest checkpoint written or being written.

        A failed save leaves the earlier checkpoints; training goes on (warned once) while
        the disk could hold the next one, else stops (``SavesFailed``)."""
        step = _first(state.env_steps)
        try:
            checkpointer.save(
                step,
                {"train_state": state, "eval_key": eval_key},
                {"config": config.to_json(), "seeds": layout, "done_iters": done, "history": history,
                 "members": members.to_json() if vmapped else None,
                 "wall_time": time.perf_counter() - start},
            )
            return step
        except CheckpointWriteError as err:
            if err.free < err.needed:
                raise SavesFailed(state, history, err) from err
            if not failures:
                report(f"warning: {err}; training goes on and saves again at the next checkpoint")
            failures.append(err)
            return saved_at if err.step == step else step  # else the previous one failed, this one is under way

    def save_last() -> int:
        """Save the state and wait for it: the run stops with it, so a failure ends the run."""
        step = saved_at if saved_at == _first(state.env_steps) else save()
        try:
            checkpointer.wait()
        except CheckpointWriteError as err:
            raise SavesFailed(state, history, err) from err
        if step != _first(state.env_steps):
            raise SavesFailed(state, history, failures[-1])
        return step

    saved_at = restored.step if restored is not None else None
    opened: list[Sink] = []
    # A signal during the last save or while it finishes is answered after it (not inside it).
    with stop_requests() as stop, contextlib.ExitStack() as cleanup:
        if checkpointer is not None:
            # Async writes finish before anything else happens; a failure of one while another
            # error ends the run is left to that error (the checkpoint was never counted).
            cleanup.callback(_close_quietly, checkpointer)
        for sink in sinks:
            sink.open(history)
            cleanup.callback(sink.close)
            opened.append(sink)
        while done < plan.iterations:
            n = plan.chunk_after(done)
            updates_before, steps_before = _first(state.updates), _first(state.env_steps)
            t0 = time.perf_counter()
            state, metrics = programs.chunk(state, hp, np.int32(n))
            jax.block_until_ready(state)
            chunk_s = time.perf_counter() - t0
            done += n
            bad = host_value(state.bad_update)
            if (bad >= 0).any():
                raise NonFiniteLossError(
                    f"non-finite loss or parameters at gradient update {int(bad.max())} "
                    f"(env steps <= {_first(state.env_steps)}); the returned state is the last good one"
                )
            eval_key, keys = programs.split(eval_key)
            line = {
                "env_steps": _first(state.env_steps),
                "updates": _first(state.updates),
                "wall_time": time.perf_counter() - start,
                "env_steps_per_s": n * plan.steps_per_iteration / chunk_s,
                "updates_per_s": (_first(state.updates) - updates_before) / chunk_s,
                **_per_seed(metrics._asdict(), vmapped),
                # The adaptive reward's gain on the task reward, where the run has one.
                **_per_seed({"reward_gain": state.reward_trend.gain} if getattr(state, "reward_trend", None) is not None
                            else {}, vmapped),
                "eval": _evaluation(programs.evaluate(state, programs.layout.replicate(keys), hp), vmapped),
            }
            history.append(line)
            for sink in opened:
                sink.write(line)
            if checkpointer is not None and checkpoint_every and (
                line["env_steps"] // checkpoint_every > steps_before // checkpoint_every
            ):
                saved_at = save()
            if budget_s is not None and time.perf_counter() - start > budget_s:
                break
            if until_success is not None and reaches(np.min(line["eval"]["success_rate"]), until_success):
                break
            if stop and done < plan.iterations:
                if checkpointer is not None:
                    saved_at = save_last()
                raise TrainingInterrupted(state, history, checkpointer.directory if checkpointer else None)
        if checkpointer is not None:
            save_last()
    return state, history


def _close_quietly(checkpointer: RunCheckpointer) -> None:
    with contextlib.suppress(CheckpointWriteError):
        checkpointer.close()


def final_evaluation(config: Config, state, episodes: int = FINAL_EVAL_EPISODES, members: Members | None = None,
                     per_task: bool = False, devices: int = 1):
    """Deterministic evaluation on fresh tasks from a key used nowhere else.

    The key depends on the seed only, so runs of different algorithms with one seed are
    evaluated on the same tasks, and so are the settings of a sweep (``members``: each
    member meets its own seed's tasks, at its own env constants, as it would trained
    alone). The run's own evaluation program plays ``config.eval_episodes`` tasks at a
    time, so nothing new compiles: one batch from the key itself when it holds
    ``episodes`` tasks, else batch i from the i-th of the key's splits, cut to
    ``episodes``. Returns numbers, or per-member lists of them; with ``per_task``, also
    the per-task ``EvalMetrics`` (NumPy, a leading member axis with ``members``). ``devices``:
    as the run was trained (its programs are reused).
    """
    vmapped = members is not None
    programs = programs_for(config, members, devices)
    hp = programs.layout.replicate(members.hyperparams(config)[0] if vmapped else config.hyperparams())
    batches = -(-episodes // config.eval_episodes)

    def batch_keys(seed: int) -> list[jax.Array]:
        key = jax.random.key(seed + FINAL_EVAL_SEED_OFFSET)
        return [key] if batches == 1 else list(jax.random.split(key, batches))

    if vmapped:
        per_member = [batch_keys(seed) for seed in members.member_seeds()]
        keys = [jax.random.wrap_key_data(np.stack([np.asarray(jax.random.key_data(k[b])) for k in per_member]))
                for b in range(batches)]
    else:
        keys = batch_keys(config.seed)
    parts = [to_host(programs.evaluate(state, programs.layout.replicate(batch_key), hp)) for batch_key in keys]
    metrics = jax.tree.map(lambda *xs: np.concatenate(xs, axis=-1)[..., :episodes], *parts)
    return (_evaluation(metrics, vmapped), metrics) if per_task else _evaluation(metrics, vmapped)
