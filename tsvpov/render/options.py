"""How to render: :class:`RenderOptions`, checked when made, and the antialiasing modes.

Antialiasing, one of :data:`AA_MODES`:

``supersample`` (the default)
    POV-Ray's own supersampling of every pixel in one parse: ``n × n`` more camera rays a
    pixel with ``n = ⌈√samples⌉`` (``samples`` 8: 3 × 3, so 10 rays with the pixel's own),
    on a regular grid, jitter off: deterministic.
``adaptive``
    POV-Ray's adaptive supersampling, jitter off: deterministic, cheaper, but pixels that
    look alike to their neighbours get one ray, so thin strands sparkle.
``accumulate``
    The paper's accumulation buffer (§4.3): ``samples`` renders, each with the image plane
    shifted by a different sub-pixel offset, averaged in linear floating point
    (docs/paper-notes.md, note 17).
``off``
    One ray per pixel.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tsvpov.render.pov import povray as pov
from tsvpov.render.pov.scene import STRAND_FORMS
from tsvpov.shade.shading import SHADING_MODES
from tsvpov.shade.shadowmap import SHADOW_MODES

AA_MODES = ("supersample", "adaptive", "accumulate", "off")
MAX_SIZE = 16384
MAX_SAMPLES = 256
#: The most tiles a still is cut into.
MAX_TILES = 256


@dataclass(frozen=True)
class RenderOptions:
    """How to render; the defaults are the CLI's. Checked when made.

    Attributes
    ----------
    width, height : int
        Image size in pixels, 1 to :data:`MAX_SIZE`.
    threads : int
        POV-Ray render threads; 0 for one per core.
    preview : bool
        No antialiasing, POV-Ray quality 4.
    aa : one of :data:`AA_MODES`
    samples : int
        Rays per pixel for ``supersample`` (rounded up to a square), renders averaged by
        ``accumulate``; 1 to :data:`MAX_SAMPLES`.
    shading : one of :data:`~tsvpov.shade.shading.SHADING_MODES`, or None
        None: the hairstyle's ``render.model``.
    shadow : one of :data:`~tsvpov.shade.shadowmap.SHADOW_MODES`, or None
        None: the hairstyle's ``render.shadow``.
    strands : one of :data:`~tsvpov.render.pov.scene.STRAND_FORMS`
    simplify : float
        Pixels: with ``segments``, samples that close to the straight line between their
        neighbours (and their colour to the blend) are not written; 0 writes every sample.
    cull : bool
        Leave out the hair the head hides from the camera, where that changes nothing
        (baked shading; :mod:`~tsvpov.render.pov.visibility`).
    alpha : bool
        An alpha channel in the image: the background transparent (templates that use
        ``TSV_Alpha``), for compositing.
    time_limit : float
        Seconds one POV-Ray run may take before it is stopped; 0 for none.
    memory_limit : int
        Bytes of address space one POV-Ray run may use; 0 for no limit.
    tiles : int
        A still traced in this many tiles, each a POV-Ray of its own holding only the hair
        it sees (:mod:`~tsvpov.render.tiles`); 0 chooses (``auto``), 1 traces it whole.
    tile_jobs : int
        Tiles traced at once, sharing the cores (here each POV-Ray has ``threads``, a
        worker elsewhere its share); 0 for one per core.
    """

    width: int = 512
    height: int = 512
    threads: int = 0
    preview: bool = False
    aa: str = "supersample"
    samples: int = 8
    shading: str | None = None
    strands: str = "segments"
    shadow: str | None = None
    alpha: bool = False
    simplify: float = 0.25
    cull: bool = True
    time_limit: float = pov.DEFAULT_TIME_LIMIT
    memory_limit: int = pov.DEFAULT_MEMORY_LIMIT
    tiles: int = 0
    tile_jobs: int = 0

    #: Fields that change how a render runs, not the image it makes.
    RUN_ONLY: ClassVar[tuple[str, ...]] = ("threads", "time_limit", "memory_limit", "tiles", "tile_jobs")

    def __post_init__(self) -> None:
        for name, choices in (("aa", AA_MODES), ("shading", SHADING_MODES), ("strands", STRAND_FORMS),
                              ("shadow", SHADOW_MODES)):
            if getattr(self, name) not in choices and not (name in ("shading", "shadow") and getattr(self, name) is None):
                raise ValueError(f"RenderOptions.{name} must be one of {', '.join(choices)}, "
                                 f"not {getattr(self, name)!r}")
        for name, lo, hi in (("width", 1, MAX_SIZE), ("height", 1, MAX_SIZE), ("samples", 1, MAX_SAMPLES),
                             ("threads", 0, 1024), ("tiles", 0, MAX_TILES), ("tile_jobs", 0, 256)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
                raise ValueError(f"RenderOptions.{name} must be an integer from {lo} to {hi}, not {value!r}")
        if not (isinstance(self.simplify, (int, float)) and 0 <= self.simplify < float("inf")):
            raise ValueError(f"RenderOptions.simplify must be a number of pixels >= 0, not {self.simplify!r}")
        if not (isinstance(self.time_limit, (int, float)) and 0 <= self.time_limit < float("inf")):
            raise ValueError(f"RenderOptions.time_limit must be a number of seconds >= 0, not {self.time_limit!r}")
        if not (isinstance(self.memory_limit, int) and self.memory_limit >= 0):
            raise ValueError(f"RenderOptions.memory_limit must be a number of bytes >= 0, not {self.memory_limit!r}")

    @property
    def limits(self) -> pov.Limits:
        """The :class:`~tsvpov.render.pov.povray.Limits` of each POV-Ray run."""
        return pov.Limits(self.time_limit, self.memory_limit)

    @property
    def antialias(self) -> tuple[str, ...]:
        """POV-Ray's antialiasing options for each pass."""
        if self.preview or self.aa in ("off", "accumulate"):
            return pov.NO_AA
        if self.aa == "adaptive":
            return pov.ADAPTIVE_AA
        return pov.supersample_aa(max(1, int(np.ceil(np.sqrt(self.samples) - 1e-9))))

    @property
    def passes(self) -> int:
        """POV-Ray renders averaged into the image: ``samples`` for ``accumulate``, else 1."""
        return self.samples if self.aa == "accumulate" and not self.preview else 1
