"""Names every part of the report shares: the algorithms in order, their labels, the success levels timed, the peer pairs."""

from __future__ import annotations

ALGOS = ("seac", "sac", "eppo", "ppo")
LABELS = {"seac": "SEAC", "sac": "SAC (5 Hz)", "eppo": "elastic PPO", "ppo": "PPO (5 Hz)"}
SUCCESS_LEVELS = (0.9, 0.95)
# Each Brax trainer run (benchmarks.peers) and the algorithm of ours it is set beside.
PEER_ALGOS = {"brax_sac_5hz": "sac", "brax_sac_elastic": "seac", "brax_ppo_5hz": "ppo", "brax_ppo_elastic": "eppo"}
