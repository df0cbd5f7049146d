"""A real step of the rolling-horizon search as kernels, and many real steps in one kernel call.

A real step after ``t`` commands is: the incumbent re-valued from the real state
(:func:`.incumbent.reevaluate`), the simulations (:func:`.search.simulate_tuples`), the root
children offered to the incumbent (:func:`.incumbent.offer`), and :func:`finish_step`: the root's
own choice when there is no incumbent command, the command executed with the world's toggle
draws, and the tree rerooted at the child it reached (or restarted at the real state).

:func:`walk_steps` runs whole real steps in a loop. A search of 100 simulations at one leg per
step takes ~60 us, and each kernel call from Python costs microseconds (numba boxes every array
argument), so a walk of fixed-size searches is driven one chunk of steps per call
(:func:`gait_search.mcts.driver.mcts_plan`); a time budget needs the clock between the parts, so
that driver calls the same kernels one by one.
"""

from __future__ import annotations

from numba import njit

from walker.rules import toggle_draw_count
from gait_search.domain import NO_LEGAL_COMMAND, domain_execute, domain_n_legs
from gait_search.mcts.incumbent import candidate_stop, offer, planned_command, reevaluate, same_state
from gait_search.mcts.search import choose, simulate_tuples
from gait_search.mcts.tree import NO_NODE, child_of, copy_state, init_node, reroot

# walk_steps' ``counters`` (read and written in place, so that an interrupted walk keeps its count)
STEP, NODES, USED, SWAPPED = range(4)
# why walk_steps returned
WALKED, NEEDS_ROOM, NEEDS_DRAWS, NO_COMMAND_LEFT = range(4)


@njit(cache=True)
def finish_step(tree, spare, queue, n_nodes, command, state, t, world, used, prm, final_mode, reuse, cfg, general,
                rng, commands, root_visits):
    """End real step ``t``: ``command`` (or the root's choice by ``final_mode`` when it is
    ``NO_LEGAL_COMMAND``) is executed on ``state`` with the world's uniforms ``world[used:]``
    (:func:`walker.rules.toggle_draw_count` of them) and recorded in ``commands[t]`` (the root's
    visits in ``root_visits[t]``); the tree is rerooted into ``spare`` at the child it reached when
    ``reuse`` and that child's state is the real one, else restarted there in place.

    Returns ``(command, node count, whether the tree is now spare, uniforms used)``; the command is
    ``NO_LEGAL_COMMAND`` (nothing done) when none is legal. ``general``: :func:`.modes.general_loop` of ``cfg``."""
    if command == NO_LEGAL_COMMAND:
        command = choose(tree, 0, final_mode, cfg, general, rng)
    if command == NO_LEGAL_COMMAND:
        return command, n_nodes, False, used
    root_visits[t] = tree.visits[0]
    k = toggle_draw_count(command)
    domain_execute(state, command, world[used:used + k], prm)
    commands[t] = command
    child = child_of(tree, 0, command)
    if reuse and child >= 0 and same_state(tree.states[child], state):
        return command, reroot(tree, child, spare, queue), True, used + k
    copy_state(tree.states[0], state)  # a fresh tree at the real state (rows past the root are never read)
    init_node(tree, 0, NO_NODE, command, t + 1, 0.0, 0)
    return command, 1, False, used + k


@njit(cache=True)
def walk_steps(tree, spare, queue, counters, t_stop, sims, state, commands, root_visits, world, first_previous, prm,
               tree_prm, cfg, general, rng, sc, net, inv_len, rim, final_mode, reuse, inc, model, inc_rng,
               has_incumbent, candidates):
    """Real steps ``counters[STEP] .. t_stop - 1`` of ``sims`` simulations each (see the module).

    ``counters`` holds the step, the node count and the uniforms of ``world`` used, updated after
    every step, and ``counters[SWAPPED]`` flips each time the tree moves into the other array set
    (the caller swaps its two when it is 1). ``first_previous`` is the command before step 0;
    ``inc`` the incumbent's arrays (``has_incumbent``: whether there is one), offered
    ``candidates`` root children per step (0: all). Returns ``WALKED``, or why it stopped early:
    ``NEEDS_ROOM`` (a search might not fit the tree), ``NEEDS_DRAWS`` (``world`` may run out) or
    ``NO_COMMAND_LEFT``. ``general``: :func:`.modes.general_loop` of ``cfg``."""
    t, n_nodes, used = counters[STEP], counters[NODES], counters[USED]
    most_draws = domain_n_legs(state)  # a step's toggle uniforms: one per commanded leg at most
    while t < t_stop:
        if n_nodes + sims > tree.parent.shape[0]:
            return NEEDS_ROOM
        if used + most_draws > world.shape[0]:
            return NEEDS_DRAWS
        previous = commands[t - 1] if t > 0 else first_previous
        if has_incumbent:
            reevaluate(inc, state, t, previous, model, cfg, inc_rng, sc)
        n_nodes = simulate_tuples(tree, n_nodes, 0, sims, tree_prm, cfg, rng, sc, net, inv_len, rim, general)
        command = NO_LEGAL_COMMAND
        if has_incumbent:
            offer(inc, tree, 0, candidate_stop(tree.n_children[0], candidates), model, cfg, inc_rng, sc)
            command = planned_command(inc, tree.step[0])
        command, n_nodes, swapped, used = finish_step(tree, spare, queue, n_nodes, command, state, t, world, used, prm,
                                                      final_mode, reuse, cfg, general, rng, commands, root_visits)
        if command == NO_LEGAL_COMMAND:
            return NO_COMMAND_LEFT
        if swapped:
            tree, spare = spare, tree
            counters[SWAPPED] ^= 1
        t += 1
        counters[STEP], counters[NODES], counters[USED] = t, n_nodes, used
    return WALKED
