"""A learned leaf value for MCTS (``walker mcts --leaf learned``, issue 10).

``V(s, steps left)`` is a small MLP (2 x 64 tanh) on the walker's observation
(:func:`walker.observation.observe_into`: modes, stretch of the attached cirri in the cell frame,
heading, previous leg, pending motion) plus ``steps left / STEPS_SCALE``. It predicts the return
the lag-aware greedy completion achieves from ``s`` over the steps left, less the committed gain,
per step left; the search's leaf value is ``committed gain + steps left * V``. The target is an
*achievable* return, so the search cannot exploit an optimistic value. Trained offline, in numpy,
by ``python -m gait_search.value.train --seed 0`` (:mod:`.train`), on states of width-32 beam gaits
on larson14 and short random detours from them; shipped as :data:`.net.DEFAULT_MODEL`; evaluated in
numba at search time (no torch).
"""
