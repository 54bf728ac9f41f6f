"""Figures of runs and evaluations, shared by notebooks and ``benchmarks.report``.

Every function takes plain data (lists, dicts, NumPy arrays: live results or JSON read
back from disk) and an optional ``ax`` to draw into (else it makes a figure), labels its
axes with units and returns the Axes (the Figure when it draws several panels).
matplotlib is optional (``pip install -e ".[report]"``) and imported at the first
drawing; no backend is chosen here, so notebooks keep theirs (a script that only saves
files calls ``matplotlib.use("Agg")``).

    from seac_jax import plot
    plot.learning_curves({"SEAC": history, "SAC": "runs/sac-0"}, metric="success_rate", x="wall_time")
    plot.episode(json.load(open("evaluation_traces.json"))[0])   # seac_jax.evaluate --trace
    plot.tradeoff(experiment.table, by="alpha_energy", mark={"paper SEAC": (0.9, 3.0)})
"""

from seac_jax.plot.canvas import save
from seac_jax.plot.curves import learning_curves, learning_curves_zoomed
from seac_jax.plot.distributions import control_steps
from seac_jax.plot.episodes import episode, episodes
from seac_jax.plot.histories import flat_points, split_settings
from seac_jax.plot.labels import axis_label
from seac_jax.plot.sweeps import tradeoff
from seac_jax.plot.tables import table

__all__ = [
    "axis_label",
    "control_steps",
    "episode",
    "episodes",
    "flat_points",
    "learning_curves",
    "learning_curves_zoomed",
    "save",
    "split_settings",
    "table",
    "tradeoff",
]
