"""The MCTS modes as named integer constants, and the setting names that select them.

The kernels branch on these integers; :class:`gait_search.configs.MCTSConfig` holds the names
(``leaf="committed"``, ...). The name -> constant maps below are the only translation between
the two, so a mode is found by its name, never by its position in a tuple.
"""

from __future__ import annotations

from gait_search.configs import BACKUPS, FINAL_CHOICES, LEAF_MODES

# leaf evaluation: what a simulation adds for the future below its leaf
LEAF_ZERO = 0  # nothing (the study's)
LEAF_COMMITTED = 1  # the displacement the forces in place will still produce (exact)
LEAF_ROLLOUT = 2  # random legal commands, then the committed part
LEAF_GREEDY = 3  # the lagged-greedy policy to a fixed depth, then the committed part
LEAF_LEARNED = 4  # the committed part plus steps left times the learned value (gait_search.value)

# final choice: which root child becomes the real command
FINAL_VISITS = 0  # most visits
FINAL_VALUE = 1  # best mean value
FINAL_BEST = 2  # best return seen below it

# backup: what a node's value is
BACKUP_MEAN = 0  # the mean of the returns through it (classic UCT)
BACKUP_MAX = 1  # their max (a deterministic model: a good path is not averaged away)

LEAF_CODES = {"zero": LEAF_ZERO, "committed": LEAF_COMMITTED, "rollout": LEAF_ROLLOUT, "greedy": LEAF_GREEDY,
              "learned": LEAF_LEARNED}
FINAL_CODES = {"visits": FINAL_VISITS, "value": FINAL_VALUE, "best": FINAL_BEST}
BACKUP_CODES = {"mean": BACKUP_MEAN, "max": BACKUP_MAX}

# every choice the settings offer has a kernel constant, and no constant lacks a name
assert set(LEAF_CODES) == set(LEAF_MODES) and set(FINAL_CODES) == set(FINAL_CHOICES)
assert set(BACKUP_CODES) == set(BACKUPS)


def general_loop(cfg) -> bool | None:
    """The search kernels' ``general`` for the settings ``cfg``: ``None`` when every node lists its children
    and there are no chance nodes (:func:`.search.simulate_listed` serves), else ``True``. numba compiles no
    branch that an ``is None`` rules out, so a listed search compiles neither sampled children nor chance nodes."""
    return None if cfg.list_all and cfg.p_chance <= 0.0 else True
