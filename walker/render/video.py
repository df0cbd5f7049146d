"""Animations: every state of a trajectory as one frame, written as a GIF (Pillow) or an MP4 (H.264
through imageio-ffmpeg's own ffmpeg binary).

Frame ``t`` is the state after step ``t`` (frame 0 = the initial state). An animation knows its
whole trajectory, so its views are fixed once (the cell window holds the outline at every heading,
the trail box the whole trail) and each frame redraws only what moves over a frozen background.

Long walks: an animation shows a window of frames (``frames="A:B"``, a Python slice of frames;
by default the whole walk, or its last :data:`~walker.render.canvas.LONG_WALK_WINDOW` steps when
it is longer), its trail panel starting where the window does, its counters those of the whole
walk. Frames are written one at a time as they are drawn (the GIF through Pillow's frame encoder,
the MP4 through ffmpeg's pipe): memory holds one frame, whatever the window.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from walker import layout
from walker.errors import WalkerInputError
from walker.render.canvas import CENTRE, check_commands, check_positive, check_states, frame_window, trail_corners
from walker.render.frame import FrameRenderer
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


def _animation_renderer(states, geometry, title, start: int, stop: int) -> FrameRenderer:
    """The renderer of frames ``start .. stop - 1``, its views fixed for them."""
    shown = states[start:stop]
    rel = shown[:, CENTRE] - shown[0, CENTRE]
    magnify = tether_magnification(geometry, max_stretch(shown, geometry.n_cirri))
    tips = tether_tips(shown, geometry.n_cirri, magnify)
    reach = np.abs(tips).max(axis=0) if len(tips) else None
    return FrameRenderer(geometry, ANIMATION_SIZE, title=title, total_steps=states.shape[0] - 1,
                         thetas=shown[:, layout.THETA], full_trail=rel, trail_extent=trail_corners(rel),
                         tether_reach=reach, magnify=magnify)


def _draw(r: FrameRenderer, states, t: int, start: int, commands) -> None:
    """Frame ``t`` of a window starting at frame ``start``: the trail since the window's start,
    the step and distance of the whole walk."""
    trail = states[start:t + 1, CENTRE] - states[start, CENTRE]
    leg = commands[t - 1] if commands is not None and t > 0 else None
    r.draw(states[t], trail=trail, step=t, distance=float(states[t, layout.CX] - states[0, layout.CX]), leg=leg,
           origin=states[start, CENTRE])


def iter_frames(states, geometry, *, legs=None, commands=None, title=None, progress=None, frames=None):
    """Yield the animation frames of ``states`` as (H, W, 3) uint8 arrays, one at a time: frames
    ``frames`` (``"A:B"`` or ``(A, B)``, a Python slice; default the whole walk, or its last 200
    steps when it is longer: :func:`walker.render.canvas.frame_window`)."""
    states = check_states(states, geometry)
    commands = check_commands(legs, commands, states.shape[0] - 1, geometry.n_cirri)
    start, stop = frame_window(frames, states.shape[0])
    r = _animation_renderer(states, geometry, title, start, stop)
    _draw(r, states, start, start, commands)  # sets the (fixed) view before the background is rendered
    r.freeze()
    try:
        for t in range(start, stop):
            _draw(r, states, t, start, commands)
            yield r.rgb()
            if progress is not None:
                progress(t + 1 - start, stop - start)
    finally:
        r.close()


def save_animation(states, geometry, path, *, legs=None, commands=None, fps=10, title=None,
                   progress: Callable[[int, int], None] | None = None, frames=None) -> Path:
    """Write the animation of a trajectory: one frame per state of the window, frame t = the state
    after step t.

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
        frames: the frames shown, ``"A:B"`` or ``(A, B)`` (a Python slice of the T+1 frames);
            default: all T+1, or the last 200 steps (201 frames) of a longer walk.

    The file is written atomically (a temporary file beside it, renamed on success), frame by
    frame as they are drawn: memory holds one frame, not the animation.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise WalkerInputError(f"{path}: an animation is a .gif or .mp4 file, not {path.suffix or 'no suffix'!r}")
    fps = check_positive(fps, "fps")
    states = check_states(states, geometry)
    commands = check_commands(legs, commands, states.shape[0] - 1, geometry.n_cirri)
    frame_window(frames, states.shape[0])  # a bad window fails before anything is drawn
    if suffix == ".mp4":
        _ffmpeg_exe()  # fail before rendering anything
    from walker.io import atomic_path

    drawn = iter_frames(states, geometry, commands=commands, title=title, progress=progress, frames=frames)
    with atomic_path(path) as tmp:
        if suffix == ".gif":
            write_gif(drawn, tmp, fps)
        else:
            _write_mp4(drawn, tmp, fps)
    return path


def write_gif(frames, path: Path, fps: float) -> int:
    """Write the RGB ``frames`` (an iterable of (H, W, 3) uint8 arrays) as a looping GIF, each frame
    encoded and written as it arrives (only the region that changed since the frame before); returns
    the number of frames. One palette serves all: frame 0's colours and a swatch of every colour a
    frame may use (frame 0 has no trail and no moving cirrus in the cell), pure and blended into the
    backgrounds."""
    from PIL import GifImagePlugin, Image

    frames = iter(frames)
    first_rgb = next(frames)
    palette = Image.fromarray(np.vstack([first_rgb, _swatch(first_rgb.shape[1])])).quantize(
        colors=GIF_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)

    def to_p(rgb):
        return Image.fromarray(rgb).quantize(palette=palette, dither=Image.Dither.NONE)

    duration = max(GIF_MIN_DELAY_MS, int(round(1000.0 / fps / 10.0)) * 10)  # GIF delays are in 1/100 s
    first = to_p(first_rgb)
    count = 1
    with open(path, "wb") as fp:
        header, _ = GifImagePlugin.getheader(first, info={"loop": 0, "duration": duration})
        fp.write(b"".join(header))
        fp.write(b"".join(GifImagePlugin.getdata(first, duration=duration, disposal=1)))
        before = np.asarray(first)
        for rgb in frames:
            image = to_p(rgb)
            now = np.asarray(image)
            changed = now != before
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            if rows.size:
                box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
            else:  # the same picture: one pixel keeps the frame (and its delay)
                box = (0, 0, 1, 1)
            fp.write(b"".join(GifImagePlugin.getdata(image.crop(box), offset=box[:2], duration=duration,
                                                     disposal=1)))
            fp.flush()  # on disk as it is drawn (nothing of it waits in memory)
            before = now
            count += 1
        fp.write(b";")
    return count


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
