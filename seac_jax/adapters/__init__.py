"""Adapters to other ecosystems, each imported only when used.

* ``seac_jax.adapters.gymnasium_env``: a Gymnasium ``Env`` (one task, NumPy in and out) and a
  ``gymnasium.vector.VectorEnv`` over the batched JAX env (needs the ``gymnasium`` extra).
* ``seac_jax.adapters.gymnax``: a gymnax-style functional interface (pure JAX, no gymnax).
* Brax needs none: ``seac_jax.env.PointMassEnv`` is a Brax ``Env``. With Brax's training
  wrappers (``brax.envs.wrappers.training.wrap``) give an ``episode_length`` below
  ``EnvParams.max_steps``: Brax's ``EpisodeWrapper`` reports an env's own time limit as a
  termination (truncation = 1 - done at its episode end), and its ``AutoResetWrapper``
  starts every episode of a batch slot from the same first task.

This package itself imports neither gymnasium nor anything heavy: it holds the Gymnasium ids
and their registration, which ``import seac_jax`` sets up (``register_gymnasium_envs_on_import``).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
import warnings

_GYMNASIUM_MODULE = "seac_jax.adapters.gymnasium_env"

GYMNASIUM_IDS: dict[str, dict] = {
    "seac_jax/PointMass-v0": {},  # elastic: action (duration, fx, fy)
    "seac_jax/PointMass5Hz-v0": {"fixed_duration": 0.2},  # the paper's 5 Hz baselines: action (fx, fy)
}
"""Each registered Gymnasium id and the constructor kwargs it stands for."""


def register_gymnasium_envs() -> None:
    """Register ``GYMNASIUM_IDS`` with Gymnasium (imports it); ids already registered are kept."""
    import gymnasium

    for env_id, kwargs in GYMNASIUM_IDS.items():
        if env_id in gymnasium.registry:
            continue
        # No max_episode_steps: the env truncates at its own EnvParams.max_steps, and a
        # TimeLimit wrapper at a fixed count would disagree with any other value.
        gymnasium.register(
            id=env_id,
            entry_point=f"{_GYMNASIUM_MODULE}:PointMassGymEnv",
            vector_entry_point=f"{_GYMNASIUM_MODULE}:PointMassVectorEnv",
            kwargs=dict(kwargs),
        )


def _register_or_warn() -> None:
    """``register_gymnasium_envs``, turning a failure into a warning: never break an import."""
    try:
        register_gymnasium_envs()
    except Exception as error:  # noqa: BLE001 - a newer gymnasium's API must not break `import gymnasium`
        warnings.warn(f"seac_jax could not register its Gymnasium ids: {error!r}", stacklevel=2)


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds no module itself: on the first ``import gymnasium`` it lets the usual finders find
    it, and registers our ids as soon as gymnasium's own module has run."""

    def find_spec(self, fullname, path=None, target=None):
        """The real spec of ``gymnasium`` with registration after its module runs; None otherwise."""
        if fullname != "gymnasium":
            return None
        # Once only; and the search below must not come back here.
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run_module = loader.exec_module

        def exec_then_register(module):
            run_module(module)
            _register_or_warn()

        # The loader object is this spec's own (finders build one per search), so
        # patching it changes nothing else.
        loader.exec_module = exec_then_register
        return spec


def register_gymnasium_envs_on_import() -> None:
    """Register the Gymnasium ids now if gymnasium is imported, else when it first is.

    Gymnasium 1.x loads no plugin entry points (0.26-0.29 did), so the ids exist only once
    seac_jax has been imported; either order works. Without importing seac_jax first,
    ``gymnasium.make("seac_jax:seac_jax/PointMass-v0")`` imports it.
    """
    if "gymnasium" in sys.modules:
        _register_or_warn()
    elif not any(isinstance(finder, _RegisterAfterGymnasium) for finder in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterGymnasium())
