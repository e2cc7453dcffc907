"""tsvpov: the thin shell volume hair model of Kim & Neumann (2000), rendered with POV-Ray.

The package follows the paper's pipeline, one module per stage::

    hairstyle.py  the hairstyle file (TOML) → frozen dataclasses
    lagrange.py   local Lagrange interpolation (boundary curves, tooth paths, strands)
    coons.py      Appendix A: Coons patches S(s, t), their derivatives and normals
    shell.py      §2.1–2.2: the thin shell volume, its grid and particle density
    particles.py  §3: the initial, straight, evenly spread hair
    comb.py       §3.1–3.4: virtual combing
    reconstruct.py §4.1: strands rebuilt through the particles and mapped to world space
    shadow.py     §4.2: probabilistic shadow
    shading.py    §4.3: Kajiya-Kay shading times the shadow
    build.py      runs the stages for a hairstyle
    render.py     §4.3, §6: POV-Ray stills, antialiasing (adaptive, accumulation buffer)
    animation.py  §5, Plate 3: morphs and keyframed surfaces, per frame
    sequence.py   many frames: parallel (process pool or Dask), manifest, resume
    video.py      frames into MP4 or GIF
    pov/          what speaks POV-Ray: scene emission, running it in a sandbox
    head.py, image.py, files.py, export.py
                  head meshes, images in and out, atomic outputs, .npz/.hair/.obj
    cli.py        the click command line
"""

__version__ = "0.1.0"
