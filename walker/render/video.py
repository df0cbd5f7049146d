"""Animations: every state of a trajectory as one frame, written as a GIF (Pillow) or an MP4 (H.264
through imageio-ffmpeg's own ffmpeg binary).

Frame ``t`` is the state after step ``t`` (frame 0 = the initial state). An animation knows its
whole trajectory, so its views are fixed once (the cell window holds the outline at every heading,
the trail box the whole trail) and each frame redraws only what moves over a frozen background.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from walker import layout
from walker.errors import WalkerInputError
from walker.render.canvas import CENTRE, check_commands, check_positive, check_states, trail_corners
from walker.render.frame import FrameRenderer, draw_frame
from walker.render.outline import max_stretch, tether_magnification, tether_tips
from walker.render.style import (ANIMATION_SIZE, ATTACHED_COLOR, BODY_EDGE, BODY_FACE, COMMAND_COLOR,
                                 FULL_TRAIL_COLOR, LABEL_COLOR, MOVING_COLOR, SCALE_COLOR, START_COLOR,
                                 TETHER_COLOR, TEXT_COLOR, TRAIL_COLOR)

VIDEO_SUFFIXES = (".gif", ".mp4")
GIF_COLORS = 255  # palette entries (of 256) the frames are quantized to
GIF_MIN_DELAY_MS = 20  # browsers stretch shorter GIF delays to 100 ms
SWATCH_BLOCK = 12  # pixels: the side of one colour's block in the palette swatch
SWATCH_MIX = (1.0, 0.75, 0.5, 0.25)  # weights of an ink blended into a background (antialiased edges)
MP4_QUALITY = 7  # imageio-ffmpeg's 0..10 scale


def _ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise WalkerInputError("MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg); use a .gif") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def _animation_renderer(states, geometry, commands, title) -> FrameRenderer:
    x0y0 = states[0, CENTRE]
    rel = states[:, CENTRE] - x0y0
    magnify = tether_magnification(geometry, max_stretch(states, geometry.n_cirri))
    tips = tether_tips(states, geometry.n_cirri, magnify)
    reach = np.abs(tips).max(axis=0) if len(tips) else None
    r = FrameRenderer(geometry, ANIMATION_SIZE, title=title, total_steps=states.shape[0] - 1,
                      thetas=states[:, layout.THETA], full_trail=rel, trail_extent=trail_corners(rel),
                      tether_reach=reach, magnify=magnify)
    draw_frame(r, states, 0, commands, x0y0)  # sets the (fixed) view before the background is rendered
    r.freeze()
    return r


def iter_frames(states, geometry, *, legs=None, commands=None, title=None, progress=None):
    """Yield the T+1 animation frames of ``states`` as (H, W, 3) uint8 arrays."""
    states = check_states(states, geometry)
    commands = check_commands(legs, commands, states.shape[0] - 1, geometry.n_cirri)
    r = _animation_renderer(states, geometry, commands, title)
    total = states.shape[0]
    x0y0 = states[0, CENTRE]
    try:
        for t in range(total):
            draw_frame(r, states, t, commands, x0y0)
            yield r.rgb()
            if progress is not None:
                progress(t + 1, total)
    finally:
        r.close()


def save_animation(states, geometry, path, *, legs=None, commands=None, fps=10, title=None,
                   progress: Callable[[int, int], None] | None = None) -> Path:
    """Write the animation of a trajectory: exactly T+1 frames, frame t = the state after step t.

    Args:
        states: (T+1, S) state vectors from :func:`walker.model.simulate_states`.
        geometry: their layout.
        path: ``*.gif`` (Pillow; byte-identical for the same input) or ``*.mp4`` (H.264 through the
            ffmpeg binary of imageio-ffmpeg).
        legs: (T,) 1-based commanded legs (0 = none): the commanded cirrus of each step is ringed.
        commands: instead of ``legs``, joint commands: a list per step of 1-based legs (``[]`` =
            none); every commanded cirrus of a step is ringed.
        fps: frames per second (> 0).
        title: text at the top of every frame.
        progress: called as ``progress(done, total)`` after each frame.

    The file is written atomically (a temporary file beside it, renamed on success). A GIF keeps
    every frame in memory as 8-bit palette images (~0.3 MB each); prefer MP4 for thousands of steps.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise WalkerInputError(f"{path}: an animation is a .gif or .mp4 file, not {path.suffix or 'no suffix'!r}")
    fps = check_positive(fps, "fps")
    states = check_states(states, geometry)
    commands = check_commands(legs, commands, states.shape[0] - 1, geometry.n_cirri)
    if suffix == ".mp4":
        _ffmpeg_exe()  # fail before rendering anything
    from walker.io import atomic_path

    frames = iter_frames(states, geometry, commands=commands, title=title, progress=progress)
    with atomic_path(path) as tmp:
        if suffix == ".gif":
            _write_gif(frames, tmp, fps)
        else:
            _write_mp4(frames, tmp, fps)
    return path


def _write_gif(frames, tmp: Path, fps: float) -> None:
    from PIL import Image

    first_rgb = next(frames)
    first = Image.fromarray(first_rgb)
    # One palette for all frames: from frame 0 and a swatch of every colour a frame may use (frame 0
    # has no trail and no moving cirrus in the cell), pure and blended into the backgrounds.
    palette = Image.fromarray(np.vstack([first_rgb, _swatch(first_rgb.shape[1])])).quantize(
        colors=GIF_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)

    def to_p(img):
        return img.quantize(palette=palette, dither=Image.Dither.NONE)

    rest = (to_p(Image.fromarray(f)) for f in frames)
    duration = max(GIF_MIN_DELAY_MS, int(round(1000.0 / fps / 10.0)) * 10)  # GIF delays are in 1/100 s
    to_p(first).save(tmp, format="GIF", save_all=True, append_images=rest, duration=duration, loop=0,
                     optimize=False, disposal=1)


def _swatch(width: int) -> np.ndarray:
    """Blocks of the frame colours, pure and blended with white and the body colour (for the palette)."""
    def rgb(h):
        return np.array([int(h[i:i + 2], 16) for i in (1, 3, 5)], dtype=np.float64)

    inks = [ATTACHED_COLOR, MOVING_COLOR, TETHER_COLOR, COMMAND_COLOR, BODY_EDGE, TRAIL_COLOR, FULL_TRAIL_COLOR,
            LABEL_COLOR, START_COLOR, SCALE_COLOR, TEXT_COLOR]
    grounds = ["#ffffff", BODY_FACE]
    colours = [rgb(BODY_FACE)]
    for ink in inks:
        for ground in grounds:
            for w in SWATCH_MIX:
                colours.append(w * rgb(ink) + (1 - w) * rgb(ground))
    block = SWATCH_BLOCK
    per_row = max(1, width // block)
    rows = -(-len(colours) // per_row)
    out = np.full((rows * block, width, 3), 255, np.uint8)
    for k, c in enumerate(colours):
        r, q = divmod(k, per_row)
        out[r * block:(r + 1) * block, q * block:(q + 1) * block] = np.round(c).astype(np.uint8)
    return out


def _write_mp4(frames, tmp: Path, fps: float) -> None:
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(str(tmp), ANIMATION_SIZE, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                         macro_block_size=16, ffmpeg_log_level="error", quality=MP4_QUALITY,
                                         output_params=["-f", "mp4"])
    writer.send(None)  # start ffmpeg (imageio-ffmpeg's own binary, see ``get_ffmpeg_exe``)
    try:
        for f in frames:
            writer.send(f)
    finally:
        writer.close()
