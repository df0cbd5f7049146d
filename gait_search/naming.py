"""How runs are named: the default folder of every command, and the problem its pictures say they solved.

A default folder name (under ``outputs/``, :func:`gait_search.results.prepare_out_dir`) is
``<what>_<layout>_k<K>_<details>``: what ran, the layout's name and the leg cap ``K``
(``--max-legs``), then what sets the run apart, so two runs on different layouts or caps never
share a name:

======================  ===========================================
``walker mcts``         ``mcts_larson14_k1_depth4_steps20_seed0``
``walker sweep``        ``sweep_mcts_depth_ring9_k1_steps15``
``walker compare``      ``compare_larson14_k14_steps20``
``walker train-dqn``    ``dqn_larson14_k1_episodes500_seed0``
``walker play-dqn``     ``dqn_play_larson14_k1_steps100_from-run1``
======================  ===========================================

The layout's name is the cirrus file's stem (``larson14`` for the built-in one); characters a
folder name should not hold become ``-``.

>>> from walker.gait import GaitRules
>>> from walker.geometry import default_geometry
>>> folder_name("mcts", default_geometry(), GaitRules(max_legs=3), "depth4", "steps30", "seed0")
'mcts_larson14_k3_depth4_steps30_seed0'
>>> problem_phrase("larson14", 1), problem_phrase("ring9", 9)
('larson14, 1 cirrus per step', 'ring9, up to 9 cirri per step')
"""

from __future__ import annotations

import re

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def layout_tag(name: str) -> str:
    """A layout's name as a part of a folder name: letters, digits, ``.``, ``_`` and ``-`` only."""
    return _UNSAFE.sub("-", str(name)).strip("-.") or "layout"


def folder_name(what: str, geometry, rules, *details: str) -> str:
    """``<what>_<layout>_k<K>_<details...>`` (empty details are left out); see the module docstring."""
    return "_".join([what, layout_tag(geometry.name), f"k{int(rules.max_legs)}", *(d for d in details if d)])


def problem_phrase(layout: str, max_legs: int) -> str:
    """The layout and the leg cap in words, for titles: ``larson14, 1 cirrus per step``."""
    cap = "1 cirrus" if int(max_legs) == 1 else f"up to {int(max_legs)} cirri"
    return f"{layout}, {cap} per step"
