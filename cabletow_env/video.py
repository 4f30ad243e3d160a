"""Write rendered frames to a video file (mp4 via imageio-ffmpeg, gif via imageio's pillow plugin).

Frames are streamed, so an iterator of frames from a running episode never
needs to sit in memory whole.  mp4 uses libx264 with the yuv420p pixel
format (plays everywhere) which needs even frame sizes: odd-sized frames are
padded with one row/column of edge pixels (never rescaled).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

__all__ = ["VIDEO_SUFFIXES", "write_video"]

VIDEO_SUFFIXES = (".mp4", ".gif")


def _check_frame(frame: np.ndarray, k: int) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim == 2:
        f = np.repeat(f[:, :, None], 3, axis=2)
    if f.ndim != 3 or f.shape[2] not in (3, 4) or f.shape[0] < 1 or f.shape[1] < 1:
        raise ValueError(f"frame {k} must be an (H, W, 3) RGB (or (H, W, 4) RGBA) array, got shape {f.shape}")
    if f.dtype != np.uint8:
        raise ValueError(f"frame {k} must be uint8, got {f.dtype}")
    return f[:, :, :3]


def _pad_even(f: np.ndarray) -> np.ndarray:
    h, w = f.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return f
    return np.pad(f, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 20) -> Path:
    """Write ``frames`` (uint8 (H, W, 3), all the same size) to ``path``; returns the path.

    The format follows the suffix: ``.mp4`` (H.264, yuv420p) or ``.gif`` (looping).
    Parent directories are created.  Returns the path written.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"video path {str(p)!r} has suffix {p.suffix!r}; allowed: {', '.join(VIDEO_SUFFIXES)}")
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    import imageio.v2 as imageio

    p.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        writer = imageio.get_writer(
            str(p), format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
            macro_block_size=2, ffmpeg_log_level="error", quality=7,
        )
    else:
        # Pillow's GIF writer takes the frame duration in milliseconds.
        writer = imageio.get_writer(str(p), format="GIF", mode="I", duration=1000.0 / fps, loop=0)
    shape = None
    n = 0
    try:
        for k, frame in enumerate(frames):
            f = _check_frame(frame, k)
            if shape is None:
                shape = f.shape
            elif f.shape != shape:
                raise ValueError(f"frame {k} has shape {f.shape}, but the first frame has shape {shape}; all frames must match")
            writer.append_data(_pad_even(f) if suffix == ".mp4" else f)
            n += 1
    except BaseException:
        writer.close()
        p.unlink(missing_ok=True)
        raise
    writer.close()
    if n == 0:
        p.unlink(missing_ok=True)
        raise ValueError("write_video got no frames")
    return p
