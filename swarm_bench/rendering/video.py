"""Write ``[T, H, W, 3]`` uint8 frames as MP4 (imageio-ffmpeg), GIF or a PNG strip (Pillow).

The format follows the file extension. Every file is written to a temporary name in the
target folder and moved into place, so a reader never sees half a video.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from swarm_bench.rendering.deps import need, quiet_fork

FORMATS = (".mp4", ".gif", ".png")
#: Frames tiled into a PNG strip (evenly spaced over the trajectory).
STRIP_FRAMES = 6


def check_path(path: str | os.PathLike) -> str:
    """The lower-case extension of ``path``; ``ValueError`` unless it is .mp4, .gif or .png."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"cannot write {os.fspath(path)!r}: the output must end in "
                         f"{', '.join(FORMATS)} (MP4 video, GIF animation or PNG strip of frames)")
    return ext


def _frames(frames) -> np.ndarray:
    arr = np.asarray(frames)
    if arr.ndim == 3:
        arr = arr[None]
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8 or arr.shape[0] == 0:
        raise ValueError(f"frames must be a non-empty [T, H, W, 3] uint8 array, got shape {arr.shape} "
                         f"dtype {arr.dtype}; swarm_bench.rendering.render(env, states) returns that")
    return arr


def _even(arr: np.ndarray) -> np.ndarray:
    """Pad height and width to even sizes (H.264 with yuv420p needs them) with edge pixels."""
    ph, pw = arr.shape[1] % 2, arr.shape[2] % 2
    if ph or pw:
        arr = np.pad(arr, ((0, 0), (0, ph), (0, pw), (0, 0)), mode="edge")
    return arr


def strip(frames, n: int = STRIP_FRAMES) -> np.ndarray:
    """``[H, k * W, 3]``: ``k = min(n, T)`` frames evenly spaced over ``frames``, side by side."""
    arr = _frames(frames)
    idx = np.unique(np.linspace(0, arr.shape[0] - 1, min(n, arr.shape[0])).round().astype(int))
    return np.concatenate(list(arr[idx]), axis=1)


def write_video(path: str | os.PathLike, frames, fps: float = 10.0) -> str:
    """Write ``frames`` ``[T, H, W, 3]`` uint8 to ``path`` at ``fps`` frames per second.

    ``.mp4``: H.264 through imageio-ffmpeg's bundled ffmpeg (odd sizes are padded by one
    pixel). ``.gif``: Pillow, looping, one palette per frame. ``.png``: one image of
    :data:`STRIP_FRAMES` evenly spaced frames side by side (``fps`` unused). Returns the
    path written.
    """
    path = os.fspath(path)
    ext = check_path(path)
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    arr = _frames(frames)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=ext)
    os.close(fd)
    try:
        if ext == ".mp4":
            _write_mp4(tmp, _even(arr), fps)
        else:
            image = need("PIL.Image", f"writing {ext} files")
            if ext == ".gif":
                ims = [image.fromarray(f) for f in arr]
                ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:], loop=0,
                            duration=max(20, round(1000 / fps)), optimize=True)
            else:
                image.fromarray(strip(arr)).save(tmp, format="PNG", optimize=True)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a video is an ordinary file
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_mp4(path: str, arr: np.ndarray, fps: float) -> None:
    imageio = need("imageio.v2", "writing MP4 videos")
    need("imageio_ffmpeg", "writing MP4 videos")  # imageio's ffmpeg plugin; ships its own binary
    # macro_block_size=1: keep the exact frame size (imageio would otherwise resize to 16s).
    with quiet_fork():
        with imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=1,
                                pixelformat="yuv420p", quality=7) as w:
            for f in arr:
                w.append_data(f)


def read_video(path: str | os.PathLike) -> np.ndarray:
    """Decode an MP4 or GIF written by :func:`write_video` back to ``[T, H, W, 3]`` uint8."""
    path = os.fspath(path)
    ext = check_path(path)
    if ext == ".mp4":
        imageio = need("imageio.v2", "reading MP4 videos")
        with quiet_fork(), imageio.get_reader(path, format="FFMPEG") as r:
            return np.stack([np.asarray(f)[..., :3] for f in r])
    image = need("PIL.Image", f"reading {ext} files")
    seq = need("PIL.ImageSequence", f"reading {ext} files")
    with image.open(path) as im:
        return np.stack([np.asarray(f.convert("RGB")) for f in seq.Iterator(im)])
