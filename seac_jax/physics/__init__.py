"""The point mass's physics, solved in closed form: one module per part.

* ``motion``: one phase's closed-form solution (ramp, curved motion under friction,
  motion at the speed limit) and its end (time up, stop, onset of the speed limit).
* ``walls``: everything the walls do (contacts, held force, velocity into a wall).
* ``discs``: touches of the round obstacle and goal along a phase.
* ``brackets``: the Newton step the event solvers (phase end, walls, discs) keep in a bracket.
* ``phases``: the phase loop of one control step for one body.
* ``batched``: the same loop for a batch, gathering the rows that need costly work.
* ``step``: ``StepOutcome`` and the ``simulate_*`` entry points the env uses.

Every function takes the env's constants (``seac_jax.env_params.EnvParams``) as an
argument, so they can be traced and vmapped by the caller; nothing here imports the task.
"""

from seac_jax.physics.batched import integrate_batch
from seac_jax.physics.phases import integrate
from seac_jax.physics.step import StepOutcome, simulate_action, simulate_step, simulate_step_batch

__all__ = ["StepOutcome", "integrate", "integrate_batch", "simulate_action", "simulate_step", "simulate_step_batch"]
