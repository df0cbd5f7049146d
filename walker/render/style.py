"""The look shared by every picture: colours, resolution and the animation's frame size.

Pure constants (no numpy, no matplotlib): the frame, the GIF palette swatch and the static figures
all read their colours here, so a colour exists once.
"""

from __future__ import annotations

DPI = 100
ANIMATION_SIZE = (720, 432)  # pixels (W, H); multiples of 16, as H.264 wants
RGB_FRAME_SIZE = (480, 360)  # pixels (W, H) of a single frame (the env's ``render_mode="rgb_array"``)
MIN_FRAME_SIZE = (64, 48)  # pixels (W, H): below this a frame has no room for its panels

# lengths: every coordinate is in the units of the layout file (Larson's file does not name them;
# his 14-cirrus cell is about 389 of them long, its span D)
UNIT = "layout units"

# cirri and the cell
ATTACHED_COLOR = "#1f5fa8"
MOVING_COLOR = "#e8731a"
TETHER_COLOR = "#0b2e59"
COMMAND_COLOR = "#c0142b"
BODY_FACE = "#f4ead2"
BODY_EDGE = "#9a8a66"
LABEL_COLOR = "#444444"  # cirrus names
SCALE_COLOR = "#555555"  # scale bar and its text
# the centre's trail
TRAIL_COLOR = "#2a7a3a"
FULL_TRAIL_COLOR = "#bbbbbb"  # the whole trail of an animation, faint behind the trail so far
START_COLOR = "#333333"  # the start of the trail
TEXT_COLOR = "#000000"  # matplotlib's default ink: titles, read-outs, ticks
# backgrounds and rules
GRID_COLOR = "#dddddd"
RULE_COLOR = "#cccccc"  # the gait diagram's grid and box edges
SWING_COLOR = "#f3f3f3"  # a gait-diagram row while the cirrus moves
