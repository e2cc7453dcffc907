"""Images in and out, with OpenImageIO: linear float pixels inside, files by extension.

POV-Ray writes linear 16-bit PNGs (``File_Gamma=1.0``); averaging (accumulation
antialiasing) happens on those linear values; PNG and TIFF outputs are then encoded sRGB,
EXR stays linear half float.

With an alpha channel (a fourth), pixels are kept premultiplied by it inside (OpenImageIO
premultiplies POV-Ray's PNG as it reads it), as EXR stores them; PNG and TIFF store colour
and alpha apart, so their colour is divided by the alpha before it is encoded.
"""

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from tsvpov.util.errors import TsvpovError
from tsvpov.util.extras import require
from tsvpov.util.files import OutputError, atomic_path

#: Image formats by extension, and the pixel type each is written in.
FORMATS = {".png": "uint8", ".tif": "uint16", ".tiff": "uint16", ".exr": "half"}
#: How the formats are described to users.
FORMAT_HELP = ".png (8-bit sRGB), .exr (linear half float) or .tif (16-bit sRGB)"


def require_images() -> Any:  # the OpenImageIO module, which ships no types
    """OpenImageIO, or an error naming the extra to install: call it before long work."""
    return require("OpenImageIO")


def read_linear(path: str | os.PathLike[str]) -> np.ndarray:
    """A linear image file as float32 pixels : (h, w, c)."""
    oiio = require_images()
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise TsvpovError(f"{path}: cannot read the image ({buf.geterror()}).")
    return np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float32)


def srgb_encode(linear: ArrayLike) -> np.ndarray:
    """IEC 61966-2-1 transfer function, for values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb_decode(encoded: ArrayLike) -> np.ndarray:
    """The inverse of :func:`srgb_encode`: sRGB values in [0, 1] to linear."""
    x = np.clip(encoded, 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def write_image(path: str | os.PathLike[str], linear: ArrayLike) -> None:
    """Write linear pixels (h, w, c) to ``path`` in the format its extension names.

    Written to a temporary file beside ``path`` and renamed: never a partial image.
    """
    oiio = require_images()
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise TsvpovError(f"{path}: unknown image format {path.suffix!r}; use {FORMAT_HELP}.")
    linear = np.asarray(linear, dtype=np.float32)
    if ext == ".exr":
        pixels = np.ascontiguousarray(linear)
    elif linear.shape[-1] == 4:
        alpha = linear[..., 3:]
        straight = np.divide(linear[..., :3], alpha, out=np.zeros_like(linear[..., :3]), where=alpha > 0)
        pixels = np.ascontiguousarray(np.concatenate([srgb_encode(straight), np.clip(alpha, 0, 1)], axis=-1),
                                      dtype=np.float32)
    else:
        pixels = np.ascontiguousarray(srgb_encode(linear), dtype=np.float32)
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, FORMATS[ext])
    if c == 4:
        spec.alpha_channel = 3
        spec.channelnames = ("R", "G", "B", "A")
        if ext != ".exr":
            spec.attribute("oiio:UnassociatedAlpha", 1)  # as given: OpenImageIO must not divide again
    if ext != ".exr":
        spec.attribute("oiio:ColorSpace", "sRGB")
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise OutputError(f"{path}: cannot write the image ({_why(oiio, path)}).")
        ok = out.write_image(pixels)
        ok = out.close() and ok
        if not ok:
            raise OutputError(f"{path}: writing the image failed ({_why(oiio, path, out)}).")


def _why(oiio, path, out=None):
    """OpenImageIO's reason, or the likely one when it gives none (it often does not for a
    full disk)."""
    reason = (out.geterror() if out is not None else "") or oiio.geterror()
    if reason:
        return reason
    try:
        free = shutil.disk_usage(Path(path).parent).free
    except OSError:
        return "no reason given"
    return "the disk is full" if free < 64 * 2**20 else "no reason given; is the folder writable?"
