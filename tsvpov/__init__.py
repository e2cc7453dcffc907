"""tsvpov: the thin shell volume hair model of Kim & Neumann (2000), rendered with POV-Ray.

The package follows the paper's pipeline, one module per stage::

    hairstyle.py  the hairstyle file (TOML) → frozen dataclasses
    lagrange.py   C¹ curves through points (boundary curves, tooth paths, strands)
    coons.py      Appendix A: Coons patches S(s, t), their derivatives and normals
    shell.py      §2.1–2.2: the thin shell volume, its grid and particle density
    particles.py  §3: the initial, straight, evenly spread hair
    comb.py       §3.1–3.4: virtual combing
    reconstruct.py §4.1: strands rebuilt through the particles and mapped to world space
    shadow.py     §4.2: probabilistic shadow
    variation.py  strands that differ: length, cut and colour, after reconstruction
    rooting.py    hair rooted on the scalp: roots moved onto the head, growing into the shell
    shading.py    §4.3: Kajiya-Kay shading times the shadow
    build.py      the model end to end: §3 for every patch, then §4.1–4.2 (NumPy only)
    render.py     §4.3, §6, the render stage: shaded strands → scene → POV-Ray → image
    pipeline.py   the composition: build → shade → scene → trace → image, in one place
    animation.py  §5, Plate 3: morphs and keyframed surfaces, per frame
    pose.py       rigid poses, for surfaces and head alike
    sequence.py   many frames: parallel (process pool or Dask), manifest, resume
    video.py      frames into MP4 or GIF
    pov/          what speaks POV-Ray: scene emission, templates, running it in a sandbox
    tomlfile.py   the checked-TOML reader of hairstyle and animation files
    head.py, image.py, files.py, export.py, metrics.py, plates.py
                  head meshes, images, atomic outputs, .npz/.hair/.obj, groom metrics,
                  the paper's plates
    budget.py     costs estimated before work, and their limits
    extras.py, constants.py, errors.py
                  optional dependencies, named numbers, errors for the user
    cli.py        the click command line: parses, calls, reports

Where the code follows a reading of the paper that is not literal, it cites
``docs/paper-notes.md`` by note number.
"""

__version__ = "0.1.0"
