"""python -m seac_jax.train: bad input exits 2 before compiling; a tiny run writes its files."""

from __future__ import annotations

import json

import jax
import pytest

from seac_jax.env_params import EnvParams
from seac_jax import loop, programs
from seac_jax import train as train_module
from seac_jax.configs import default_preset

# The values of tests/tiny.py's tiny_config("seac"), so this process compiles their programs once.
TINY = [
    "--num-envs", "8", "--total-steps", "112", "--lr-final-fraction", "0.3", "--actor-widths", "16", "--critic-widths", "16",
    "--batch-size", "16", "--buffer-size", "256", "--warmup-steps", "32", "--updates-per-step", "2",
    "--eval-every", "32", "--eval-episodes", "8", "--env.substeps", "2", "--no-progress",
]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--num-envs", "0"], "num_envs=0"),
        (["--num-envs", "-3"], "num_envs=-3"),
        (["--actor-widths"], "actor_widths=()"),
        (["--critic-widths", "64", "-1"], "critic_widths=(64, -1)"),
        (["--actor-lr", "nan"], "actor_lr=nan"),
        (["--critic-lr", "0"], "critic_lr=0.0"),
        (["--algo", "nope"], "algo='nope'"),
        (["--algo", "ppo", "--minibatches", "3", "--unroll-length", "5", "--num-envs", "8"], "minibatches=3"),
        (["--algo", "eppo", "--gae-lambda", "2"], "gae_lambda=2.0"),
        (["--algo", "eppo", "--batch-size", "64"], "Unrecognized options: --batch-size"),
        (["--algo", "sac", "--target-entropy", "inf"], "target_entropy=inf must be a finite number or None"),
        (["--algo", "ppo", "--value-clip-eps", "-1"], "value_clip_eps=-1.0"),
        (["--gamma", "1.0"], "gamma=1.0"),
        (["--batch-size", "4096", "--buffer-size", "1024"], "batch_size=4096"),
        (["--preset", "fast"], "invalid choice: 'fast'"),
        (["--sweep", "num_envs=8,16"], "cannot sweep 'num_envs': it is static"),
        (["--sweep", "alpha_energy=1,x"], "'x' is not a number"),
        (["--sweep", "bogus=1"], "sweepable fields: gamma, lr_final_fraction"),
        (["--sweep", "alpha_energy"], "must look like FIELD=V1,V2"),
        (["--sweep", "mass=0,1"], "env.mass=0.0 must be a finite number > 0"),
        (["--seed", "0,a"], "comma-separated integers"),
        (["--seed", "0,0"], "must be distinct"),
        (["--seeds", "0"], "--seeds=0 must be >= 1"),
        (["--final-episodes", "0"], "--final-episodes=0 must be >= 1"),
        (["--seeds", "2", "--seed", "1,2"], "exclude each other"),
        (["--env.mass", "-2"], "env.mass=-2.0 must be a finite number > 0"),
        (["--env.bogus", "1"], "Unrecognized options: --env.bogus"),
        (["--num-envs", "many"], "'many'"),
        (["--seed", "-1"], "seed=-1 must be an integer >= 0"),
    ],
)
def test_bad_arguments_exit_2_with_the_value(args, needle, capsys, monkeypatch):
    # Nothing may be compiled before the arguments are checked.
    monkeypatch.setattr(train_module, "run_experiment", lambda *a, **k: pytest.fail("trained with bad arguments"))
    with pytest.raises(SystemExit) as exc:
        train_module.main(args)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_tiny_run_writes_config_metrics_and_final_eval(tmp_path):
    run_dir = tmp_path / "run"
    assert train_module.main(TINY + ["--algo", "seac", "--run-dir", str(run_dir), "--seed", "3", "--final-episodes", "16"]) == 0
    config = json.loads((run_dir / "config.json").read_text())
    assert config["algo"] == "seac" and config["num_envs"] == 8 and config["seed"] == 3
    lines = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert len(lines) >= 3
    for key in ("env_steps", "updates", "wall_time", "critic_loss", "actor_loss", "alpha", "eval"):
        assert key in lines[0]
    assert [line["env_steps"] for line in lines] == sorted(line["env_steps"] for line in lines)
    final = json.loads((run_dir / "final_eval.json").read_text())
    for key in ("success_rate", "crash_rate", "timeout_rate", "mean_return", "median_control_steps", "mean_task_time", "energy_per_task"):
        assert key in final
    assert final["episodes"] == 16
    # The run ends with a deployable policy beside its results.
    from seac_jax.policy import load

    assert load(str(run_dir / "policy.npz")).action_dim == 3


@pytest.mark.slow  # ~1 min (trains in subprocesses); CI runs it in the slow pass
def test_no_recompilation_across_chunks():
    compiles = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: compiles.append(event) if event == "/jax/core/compile/backend_compile_duration" else None
    )
    def count(total_steps, fresh=True):
        cfg = default_preset(
            "seac", num_envs=8, total_steps=total_steps, actor_widths=(16,), critic_widths=(16,), batch_size=16,
            buffer_size=256, warmup_steps=32, updates_per_step=2, eval_every=32, eval_episodes=8, env=EnvParams(substeps=2),
        )
        if fresh:
            programs._cached_programs.cache_clear()  # build every program anew, as a fresh process would
        before = len(compiles)
        _, history = loop.train(cfg)
        return len(compiles) - before, len(history)

    count(96)  # warm the caches of everything outside the chunk loop
    few, n_few = count(96)
    many, n_many = count(288)
    assert n_many > n_few
    assert many == few, (few, many)
    # A run of another length (another learning-rate horizon) in the same process compiles nothing.
    assert count(160, fresh=False)[0] == 0


@pytest.mark.parametrize("algo,field,doc", [
    ("seac", "--updates-per-step", "Gradient updates per vectorised env step"),
    ("eppo", "--gae-lambda", "GAE lambda"),
])
def test_help_is_generated_from_the_config_fields(algo, field, doc, capsys):
    with pytest.raises(SystemExit) as exc:
        train_module.main(["--algo", algo, "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert field in out and doc in out and "--run-dir" in out and "--resume" in out


# Each value differs from the config dataclass's own default, so the help must come from the preset.
@pytest.mark.parametrize("algo,preset,field,value", [
    ("eppo", "default", "PPO ratio clipping.", "0.05"),
    ("eppo", "default", "Shuffled minibatches per pass.", "32"),  # elastic PPO's own (configs.ALGO_PRESETS)
    ("ppo", "default", "Shuffled minibatches per pass.", "16"),  # its family's, beside it
    ("ppo", "paper", "Adam learning rate of policy and value networks.", "0.0003"),
    ("seac", "paper", "Adam learning rate of the policy.", "0.0002"),
])
def test_help_shows_the_chosen_presets_values(algo, preset, field, value, capsys):
    with pytest.raises(SystemExit):
        train_module.main(["--algo", algo, "--preset", preset, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert f"{field} (default: {value})" in out
