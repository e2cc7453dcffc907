"""Frames into a video: MP4 (H.264, through the ffmpeg that imageio-ffmpeg ships) or GIF
(through OpenImageIO). Written to a temporary file and renamed, like every output."""

import os
import subprocess
from pathlib import Path

import numpy as np

from .errors import TsvpovError
from .extras import require
from .files import atomic_path, temporary_folder

VIDEO_FORMATS = (".mp4", ".gif")
#: Frame rate of videos whose frames say none (no animation manifest beside them).
DEFAULT_FPS = 24.0


def encode(frames, output, *, fps):
    """Assemble frame images, in order, into ``output``.

    Parameters
    ----------
    frames : list of Path
        PNG frames of one size.
    output : Path
        ``.mp4`` or ``.gif``.
    fps : float
    """
    output = Path(output)
    frames = [Path(f) for f in frames]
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


def gif_delay(fps):
    """A GIF frame's delay for ``fps``: in hundredths of a second, the nearest whole
    number (GIF can store no finer), at least 1."""
    return max(1, round(100.0 / fps))


def _mp4(frames, output, fps):
    with atomic_path(output) as tmp, temporary_folder("encode") as seq:
        # A numbered sequence of links: frames need not be numbered from 1 or without gaps.
        for i, f in enumerate(frames):
            os.symlink(f.resolve(), Path(seq) / f"{i:06d}.png")
        cmd = [_ffmpeg(), "-y", "-loglevel", "error", "-framerate", f"{fps:g}", "-i", str(Path(seq) / "%06d.png"),
               "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
               "-movflags", "+faststart", "-f", "mp4", str(tmp)]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            raise TsvpovError(f"{output}: ffmpeg failed: {out.stderr.strip()[-1500:]}")


def _gif(frames, output, fps):
    oiio = require("OpenImageIO")

    images = []
    for f in frames:
        buf = oiio.ImageBuf(str(f))
        pixels = buf.get_pixels(oiio.UINT8)
        if pixels is None:
            raise TsvpovError(f"{f}: cannot read the frame ({buf.geterror()}).")
        images.append(np.asarray(pixels)[..., :3])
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
