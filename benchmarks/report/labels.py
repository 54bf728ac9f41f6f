"""Names every part of the report shares: the algorithms in order, their labels, the success levels timed, the peer pairs."""

from __future__ import annotations

from benchmarks import peers

ALGOS = ("seac", "sac", "eppo", "ppo")
LABELS = {"seac": "SEAC", "sac": "SAC (5 Hz)", "eppo": "elastic PPO", "ppo": "PPO (5 Hz)"}
SUCCESS_LEVELS = (0.9, 0.95)
# Each Brax trainer run of a full report and the algorithm of ours it is set beside.
PEER_ALGOS = {peers.run_name(*variant): peers.our_algo(*variant) for variant in peers.VARIANTS}
# Fresh tasks every algorithm and seed meets: a few (the paper's 100, for Figure 5) and many.
TASKS_FEW, TASKS_MANY = 100, 1000


def task_counts(data: dict) -> tuple[int, int]:
    """(few, many): how many tasks the report's two evaluations ran (a --tiny run runs fewer)."""
    s = data["settings"]
    return s.get("tasks_few", TASKS_FEW), s.get("tasks_many", TASKS_MANY)
