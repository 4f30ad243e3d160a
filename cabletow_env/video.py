"""Write rendered frames to a video file (mp4 via imageio-ffmpeg, gif via imageio's pillow plugin).

Frames are streamed, so an iterator of frames from a running episode never
needs to sit in memory whole.  mp4 uses libx264 with the yuv420p pixel
format (plays everywhere) which needs even frame sizes: odd-sized frames are
padded with one row/column of edge pixels (never rescaled).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

__all__ = ["VIDEO_SUFFIXES", "VideoWriter", "check_writable", "write_video"]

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


class VideoWriter:
    """Streams frames to a video file one at a time (nothing but the encoder's buffer stays in memory).

    ``VideoWriter(path, fps)`` checks the suffix and that the file can be created before any frame
    exists; :meth:`append` encodes one frame; :meth:`close` finishes the file and returns its path (an
    error if no frame was written); :meth:`abort` closes and deletes a partial file.  As a context
    manager it closes on success and aborts on an exception."""

    def __init__(self, path: str | Path, fps: float = 20):
        p = Path(path)
        self.suffix = p.suffix.lower()
        if self.suffix not in VIDEO_SUFFIXES:
            raise ValueError(f"video path {str(p)!r} has suffix {p.suffix!r}; allowed: {', '.join(VIDEO_SUFFIXES)}")
        if isinstance(fps, bool) or not (isinstance(fps, (int, float)) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        check_writable(p, "video")
        import imageio.v2 as imageio

        self.path = p
        if self.suffix == ".mp4":
            self._writer = imageio.get_writer(
                str(p), format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
                macro_block_size=2, ffmpeg_log_level="error", quality=7,
            )
        else:
            # Pillow's GIF writer takes the frame duration in milliseconds.
            self._writer = imageio.get_writer(str(p), format="GIF", mode="I", duration=1000.0 / fps, loop=0)
        self._shape = None
        self.frames = 0

    def append(self, frame: np.ndarray) -> None:
        f = _check_frame(frame, self.frames)
        if self._shape is None:
            self._shape = f.shape
        elif f.shape != self._shape:
            raise ValueError(f"frame {self.frames} has shape {f.shape}, but the first frame has shape "
                             f"{self._shape}; all frames must match")
        self._writer.append_data(_pad_even(f) if self.suffix == ".mp4" else f)
        self.frames += 1

    def abort(self) -> None:
        self._writer.close()
        self.path.unlink(missing_ok=True)

    def close(self) -> Path:
        if self.frames == 0:
            self.abort()
            raise ValueError("write_video got no frames")
        self._writer.close()
        return self.path

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def check_writable(path: str | Path, what: str = "output") -> Path:
    """Create ``path``'s parent directories and check that ``path`` can be written, before any work is done;
    ``ValueError`` naming the path otherwise (a directory, an unwritable file or directory)."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{what} path {str(p)!r} is a directory; give a file name")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"{what} path {str(p)!r}: cannot create its directory ({e.strerror})") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{what} path {str(p)!r} exists and is not writable")
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise ValueError(f"{what} path {str(p)!r}: directory {str(p.parent)!r} is not writable")
    return p


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 20) -> Path:
    """Write ``frames`` (uint8 (H, W, 3), all the same size) to ``path``; returns the path.

    The format follows the suffix: ``.mp4`` (H.264, yuv420p) or ``.gif`` (looping).
    Parent directories are created.  Frames are consumed one at a time (see :class:`VideoWriter`).
    """
    w = VideoWriter(path, fps)
    try:
        for frame in frames:
            w.append(frame)
    except BaseException:
        w.abort()
        raise
    return w.close()
