"""Frames into a video: MP4 (H.264, through the ffmpeg that imageio-ffmpeg ships) or GIF
(through OpenImageIO). Written to a temporary file and renamed, like every output."""

import os
import stat
import subprocess
import tempfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.extras import require
from tsvpov.util.files import UnreadableInput, atomic_path, read_regular, temporary_folder

VIDEO_FORMATS = (".mp4", ".gif")
#: Frame rate of videos whose frames say none (no animation manifest beside them).
DEFAULT_FPS = 24.0
#: The frame rates a video may have (the CLI's ``--fps``).
MIN_FPS, MAX_FPS = 0.1, 1000.0
#: The most bytes a frame may have: a 4096² 16-bit RGBA PNG of noise is 128 MiB, and
#: tsvpov's frames are far smaller; each frame is read whole, one at a time.
FRAME_LIMIT = 2**30


class FrameError(TsvpovError):
    """A frame or frame rate a video cannot be made of: bad input, exit status 2."""

    exit_code = 2


def check_fps(fps: float, *, source: str = "the frame rate") -> float:
    """``fps`` as a float from :data:`MIN_FPS` to :data:`MAX_FPS`; else :class:`FrameError`
    naming ``source`` (where the rate came from)."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not MIN_FPS <= fps <= MAX_FPS:
        raise FrameError(f"{source}: {shown(fps, 40)} is not a frame rate from {MIN_FPS:g} to {MAX_FPS:g} "
                         "frames a second; give one with --fps.")
    return float(fps)


def check_frame_files(frames: Iterable[str | os.PathLike[str]]) -> None:
    """Refuse, without opening any, frames that are not plain regular files of at most
    :data:`FRAME_LIMIT` bytes: a link (to ``/dev/zero``, or to a file of someone else's
    that would be encoded), a FIFO, a device, a folder. Raises :class:`FrameError`."""
    for f in frames:
        try:
            st = os.lstat(f)
        except OSError as e:
            raise FrameError(f"{shown(f, 200)}: cannot read the frame ({e.strerror}).") from None
        if stat.S_ISLNK(st.st_mode):
            raise FrameError(f"{shown(f, 200)}: the frame is a symbolic link; videos are made only of the plain "
                             "files in the frames folder (a link may name any file of this machine). Copy the "
                             "frame itself into place, or render it again with `tsvpov animate`.")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a file")
            raise FrameError(f"{shown(f, 200)}: the frame is {kind}, not a regular file; remove it or render it "
                             "again with `tsvpov animate`.")
        if st.st_size > FRAME_LIMIT:
            raise FrameError(f"{shown(f, 200)}: the frame is {st.st_size:,} bytes, more than the {FRAME_LIMIT:,} "
                             "a frame may have; it is not a frame tsvpov rendered.")


def read_frame(path: str | os.PathLike[str]) -> bytes:
    """A frame's bytes, read once without following a link or blocking (a swap after
    :func:`check_frame_files` is caught too) : bytes. Raises :class:`FrameError`."""
    try:
        return read_regular(path, limit=FRAME_LIMIT, what="frame")
    except UnreadableInput as e:
        raise FrameError(str(e)) from None


def encode(frames: Iterable[str | os.PathLike[str]], output: str | os.PathLike[str], *, fps: float) -> None:
    """Assemble frame images, in order, into ``output``.

    Parameters
    ----------
    frames : list of Path
        PNG frames of one size.
    output : Path
        ``.mp4`` or ``.gif``.
    fps : float
        From :data:`MIN_FPS` to :data:`MAX_FPS`.

    Every frame must be a plain regular file (:func:`check_frame_files`); each is read
    once, by tsvpov (:func:`read_frame`), and handed on: neither ffmpeg nor OpenImageIO
    opens a path of the frames folder.
    """
    output = Path(output)
    frames = [Path(f) for f in frames]
    fps = check_fps(fps)
    check_frame_files(frames)
    if not frames:
        raise TsvpovError(f"{output}: there are no frames to assemble.")
    if not output.parent.is_dir():
        raise TsvpovError(f"{output}: the folder {output.parent} does not exist; create it first.")
    ext = output.suffix.lower()
    if ext == ".mp4":
        _mp4(frames, output, fps)
    elif ext == ".gif":
        _gif(frames, output, fps)
    else:
        raise TsvpovError(f"{output}: unknown video format {output.suffix!r}; use {' or '.join(VIDEO_FORMATS)}.")


def _ffmpeg():
    return require("imageio_ffmpeg").get_ffmpeg_exe()


def gif_delay(fps: float) -> int:
    """A GIF frame's delay for ``fps``: in hundredths of a second, the nearest whole
    number (GIF can store no finer), at least 1."""
    return max(1, round(100.0 / fps))


def _mp4(frames, output, fps):
    # The frames go to ffmpeg through a pipe, one read at a time: it opens no path of the
    # frames folder, and they need not be numbered from 1 or without gaps.
    cmd = [_ffmpeg(), "-y", "-loglevel", "error", "-f", "image2pipe", "-framerate", f"{fps:g}", "-c:v", "png",
           "-i", "pipe:0", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
           "-movflags", "+faststart", "-f", "mp4"]
    with atomic_path(output) as tmp, tempfile.TemporaryFile() as errors:
        proc = subprocess.Popen([*cmd, str(tmp)], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=errors)
        try:
            try:
                for f in frames:
                    proc.stdin.write(read_frame(f))
                proc.stdin.close()
            except BrokenPipeError:  # ffmpeg stopped; its message says why
                pass
            returncode = proc.wait()
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        finally:
            try:
                proc.stdin.close()
            except BrokenPipeError:
                pass
        if returncode != 0:
            errors.seek(0)
            message = errors.read()[-1500:].decode("utf-8", "replace").strip()
            raise TsvpovError(f"{output}: ffmpeg failed: {message or f'exit status {returncode}'}")


def _gif(frames, output, fps):
    oiio = require("OpenImageIO")

    images = []
    with temporary_folder("encode") as work:
        # OpenImageIO reads a private copy of each frame, read once by tsvpov
        copy = work / "frame.png"
        for f in frames:
            copy.write_bytes(read_frame(f))
            buf = oiio.ImageBuf(str(copy))
            pixels = buf.get_pixels(oiio.UINT8)
            if pixels is None:
                raise TsvpovError(f"{f}: cannot read the frame ({buf.geterror()}).")
            images.append(np.asarray(pixels)[..., :3])
            del buf
            copy.unlink()
    h, w = images[0].shape[:2]
    for f, img in zip(frames, images):
        if img.shape[:2] != (h, w):
            raise TsvpovError(f"{f}: is {img.shape[1]}x{img.shape[0]}, the first frame {w}x{h}; "
                              "frames of one video must share a size.")
    spec = oiio.ImageSpec(w, h, 3, "uint8")
    # OpenImageIO writes the delay as 100 · den / num, truncated: 100/d makes it exactly d.
    spec.attribute("FramesPerSecond", oiio.TypeRational, (100, gif_delay(fps)))
    spec.attribute("oiio:LoopCount", 0)
    with atomic_path(output) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), [spec] * len(images)):
            raise TsvpovError(f"{output}: cannot write the GIF ({oiio.geterror()}).")
        for i, img in enumerate(images):
            if i and not out.open(str(tmp), spec, "AppendSubimage"):
                raise TsvpovError(f"{output}: cannot append frame {i + 1} ({oiio.geterror()}).")
            out.write_image(np.ascontiguousarray(img))
        out.close()
