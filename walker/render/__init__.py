"""Pictures of the cirrus walker: animations (GIF/MP4), single RGB frames, trail and gait diagrams.

Everything draws with matplotlib's Agg canvas on a :class:`matplotlib.figure.Figure` (no pyplot,
no global state, no display needed); matplotlib loads only when a function here is first called.

A *frame* (:func:`render_rgb`, every frame of :func:`save_animation`) shows the real layout in the
cell's current pose, read from the state vector (layout in :mod:`walker.layout`):

* the cell body, a smooth outline around the cirrus bases (their convex hull padded by a disk),
  moved and rotated with the cell, and an arrow along the heading ``theta``;
* every cirrus at its base ``b_i``, coloured by mode (attached / moving), labelled with its name;
* the tether ``b_i -> p_i`` of every attached cirrus, magnified by a stated factor (``tethers x200``
  for Larson's layout: a stretch is at most ~0.5 units against a ~390-unit cell);
* the commanded leg of the step that led to this frame (a ring), when the legs are known;
* a second panel with the centre's trail ``(x - x0, y - y0)`` at its own zoomed scale (the cell
  moves ~0.1 units per step), and the step counter, distance ``x - x0`` and heading.

The view follows the cell (the centre stays in the middle of the cell panel); the motion is read
in the trail panel. Frame ``t`` of an animation is the state after step ``t`` (frame 0 = initial).

Where things are: :mod:`~walker.render.frame` draws one frame, :mod:`~walker.render.video` writes
animations, :mod:`~walker.render.figures` the static figures (a new picture goes there);
:mod:`~walker.render.style` holds the colours and sizes, :mod:`~walker.render.canvas` the input
checks and figure helpers, :mod:`~walker.render.outline` the cell's drawn shape.

>>> from walker.model import simulate_states
>>> from walker.geometry import default_geometry
>>> g = default_geometry()
>>> states = simulate_states([12, 3, 2, 14] * 5, g)
>>> render_rgb(states[-1], g, trail=states[:, :2]).shape
(360, 480, 3)
"""

from walker.render.figures import gait_rows, save_gait_diagram, save_layout_figure, save_trajectory_png
from walker.render.frame import FrameRenderer, draw_frame, render_rgb
from walker.render.outline import body_outline, tether_magnification
from walker.render.style import (ANIMATION_SIZE, ATTACHED_COLOR, BODY_EDGE, BODY_FACE, COMMAND_COLOR, DPI,
                                 MOVING_COLOR, TETHER_COLOR, TRAIL_COLOR, UNIT)
from walker.render.video import VIDEO_SUFFIXES, iter_frames, save_animation

__all__ = ["save_animation", "iter_frames", "render_rgb", "save_trajectory_png", "save_gait_diagram",
           "save_layout_figure", "gait_rows", "UNIT",
           "FrameRenderer", "draw_frame", "body_outline", "tether_magnification", "ANIMATION_SIZE", "DPI",
           "VIDEO_SUFFIXES", "ATTACHED_COLOR", "MOVING_COLOR", "TETHER_COLOR", "COMMAND_COLOR", "BODY_FACE",
           "BODY_EDGE", "TRAIL_COLOR"]
