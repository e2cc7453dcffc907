"""Optional dependencies, each imported through one helper that names the extra to install.

The model (``tsvpov build``) needs only NumPy and click. Rendering needs OpenImageIO (images),
trimesh (head meshes) and Numba (the light maps' loops), videos need imageio-ffmpeg, Dask
renders frames on a cluster, and USD files (out, and guide curves in) need usd-core; each is a ``pip install 'tsvpov[...]'`` extra (``[all]`` has every
one, and ``make setup`` installs that).
"""

import importlib
from types import ModuleType

from tsvpov.util.errors import TsvpovError
from tsvpov.util.interrupts import deferred

#: Import name → (extra, what it is for, the PyPI package).
EXTRAS = {
    "OpenImageIO": ("render", "reading and writing images", "openimageio"),
    "trimesh": ("render", "head meshes", "trimesh"),
    "numba": ("render", "the light-aware shadow's compiled loops", "numba"),
    "imageio_ffmpeg": ("video", "MP4 video", "imageio-ffmpeg"),
    "distributed": ("dask", "rendering on Dask", "dask[distributed]"),
    "pxr": ("usd", "USD files", "usd-core"),
}


class MissingExtra(TsvpovError):
    """An optional dependency is not installed; the message says which extra brings it."""


def require(module: str) -> ModuleType:
    """Import an optional dependency by its import name, or say how to install it."""
    extra, purpose, package = EXTRAS[module]
    try:
        with deferred():  # Ctrl-C in the middle of OpenImageIO's import aborts the process
            return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(
            f"{purpose} needs the Python package {package}, which is not installed: "
            f"pip install 'tsvpov[{extra}]' (or 'tsvpov[all]'; `make setup` installs every extra)."
        ) from None
