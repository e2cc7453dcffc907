"""The command line, ``tsvpov``: a click group (:mod:`.app`), its shared options
(:mod:`.options`), and the commands, by what they work on: the model (:mod:`.build`), stills
(:mod:`.render`), animations (:mod:`.animate`) and the paper's plates (:mod:`.plates`).

The commands parse, call the stages below and report; what they hand on is a checked
:class:`~tsvpov.style.hairstyle.Hairstyle` or :class:`~tsvpov.anim.keys.Animation` and one
:class:`~tsvpov.render.options.RenderOptions`.
"""

from tsvpov.cli import animate, build, plates, render  # noqa: F401  (each registers its commands)
from tsvpov.cli.app import main

__all__ = ["main"]
