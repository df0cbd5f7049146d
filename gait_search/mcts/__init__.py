"""Depth-limited Monte Carlo tree search with a rolling horizon, on snapshot-holding array trees.

The package follows DeepMind's mctx: the tree is a :class:`Tree` of named arrays
(:mod:`.tree`), one simulation is the kernels select / expand / evaluate / backup
(:mod:`.search`), the modes are named integer constants (:mod:`.modes`), and
:func:`mcts_plan` (:mod:`.planner`) plans a whole horizon, one real command per search.
Settings: :class:`gait_search.configs.MCTSConfig`.

>>> from gait_search.domain import Problem
>>> from gait_search.mcts import MCTSConfig, mcts_plan
>>> plan = mcts_plan(Problem.make(5), MCTSConfig(simulations=20), seed=0)
>>> len(plan.legs)
5
"""

from gait_search.configs import MCTSConfig
from gait_search.mcts.modes import (BACKUP_MAX, BACKUP_MEAN, FINAL_BEST, FINAL_VALUE, FINAL_VISITS, LEAF_COMMITTED,
                                    LEAF_GREEDY, LEAF_ROLLOUT, LEAF_ZERO)
from gait_search.mcts.planner import SearchTree, mcts_plan
from gait_search.mcts.search import backup, choose, evaluate, expand, select, simulate, ucb_child
from gait_search.mcts.tree import ILLEGAL, NO_PARENT, UNEXPANDED, Tree, new_tree, reroot

__all__ = ["MCTSConfig", "mcts_plan", "SearchTree", "Tree", "new_tree", "reroot", "select", "expand", "evaluate",
           "backup", "simulate", "choose", "ucb_child", "UNEXPANDED", "ILLEGAL", "NO_PARENT", "LEAF_ZERO",
           "LEAF_COMMITTED", "LEAF_ROLLOUT", "LEAF_GREEDY", "FINAL_VISITS", "FINAL_VALUE", "FINAL_BEST",
           "BACKUP_MEAN", "BACKUP_MAX"]
