"""The named choices of the planners, in a module light enough for the CLI to import at start-up."""

LEAF_MODES = ("zero", "committed", "rollout", "greedy")
FINAL_CHOICES = ("visits", "value", "best")
BACKUPS = ("mean", "max")
GREEDY_SCORES = ("lagged", "immediate")
TIE_RULES = ("random", "lowest")
PLANNERS = ("mcts", "beam", "greedy", "random")
