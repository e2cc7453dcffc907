"""Writing built hair, in the format its extension names: ``.npz`` (all arrays), ``.hair`` (Cem Yuksel's format), ``.obj``, and
USD (:mod:`tsvpov.exchange.usd`: ``.usda``, ``.usdc``, ``.usd``).

Every writer goes through :func:`tsvpov.util.files.atomic_output`: the data lands in a temporary file beside
the target, which is renamed into place only once complete, so a failed run never leaves a
partial file. Writers are deterministic: the same groom gives the same bytes.
"""

import os
from collections.abc import Sequence
from pathlib import Path

from tsvpov.exchange.hair import write_hair
from tsvpov.exchange.npz import write_npz
from tsvpov.exchange.obj import write_obj
from tsvpov.exchange.usd import FORMATS as USD_FORMATS, write_usd
from tsvpov.geometry.head import Mesh
from tsvpov.model.build import Groom
from tsvpov.style.hairstyle import DEFAULT_HEAD_COLOR, DEFAULT_METERS_PER_UNIT
from tsvpov.util.errors import TsvpovError

FORMATS = (".npz", ".hair", ".obj") + USD_FORMATS


def write(groom: Groom, path: str | os.PathLike[str], *, head: Mesh | None = None,
          meters_per_unit: float = DEFAULT_METERS_PER_UNIT, head_color: Sequence[float] = DEFAULT_HEAD_COLOR) -> None:
    """Write ``groom`` in the format named by ``path``'s extension.

    ``head`` (a Mesh or None), its colour and ``meters_per_unit`` go into USD, which has room
    for them.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise TsvpovError(f"{path}: unknown output format {path.suffix!r}; use one of {', '.join(FORMATS)}.")
    if not path.parent.is_dir():
        raise TsvpovError(f"{path}: the folder {path.parent} does not exist; create it first.")
    if suffix in USD_FORMATS:
        write_usd(groom, path, head=head, meters_per_unit=meters_per_unit, head_color=head_color)
    else:
        {".npz": write_npz, ".hair": write_hair, ".obj": write_obj}[suffix](groom, path)
