"""The tiny configs tests train with (shared, so one process compiles each program once)."""

from __future__ import annotations

from seac_jax.env_params import EnvParams
from seac_jax.configs import default_preset


def tiny_config(algo: str, **overrides):
    """A run of a few seconds: 8 envs, (16,) networks, chunks whose last one is short."""
    if algo in ("seac", "sac"):
        # 4 warm-up steps, then 10 iterations in chunks of 4, 4 and 2.
        base = dict(num_envs=8, total_steps=8 * 14, actor_widths=(16,), critic_widths=(16,), batch_size=16,
                    buffer_size=256, warmup_steps=32, updates_per_step=2, eval_every=32, eval_episodes=8,
                    env=EnvParams(substeps=2), lr_final_fraction=0.3, seed=5)
    else:
        # 5 iterations in chunks of 2, 2 and 1.
        base = dict(num_envs=8, unroll_length=4, epochs=2, minibatches=2, total_steps=8 * 4 * 5, actor_widths=(16,),
                    critic_widths=(16,), eval_every=8 * 4 * 2, eval_episodes=8, env=EnvParams(substeps=2), lr_final_fraction=0.3,
                    seed=5)
    return default_preset(algo, **(base | overrides))
