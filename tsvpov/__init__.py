"""tsvpov: the thin shell volume hair model of Kim & Neumann (2000), rendered with POV-Ray.

The package is the paper's pipeline, one subpackage a stage; each imports only from the
stages above it in this list (``tests/test_packaging.py`` keeps it so)::

    util/      errors, named numbers, atomic files, checked TOML, budgets, extras, signals
    geometry/  curves (Lagrange), Coons patches (Appendix A), head meshes, poses
    model/     §2–§4.2: shell, initial hair, comb, reconstruction, shadow, rooting,
               variation, and build, the model end to end (NumPy only)  → Groom
    shade/     §4.3: Kajiya-Kay and fibre shading, opacity shadow maps   → StrandColors
    style/     the hairstyle file → Hairstyle; a starting hairstyle (new), guide curves in
    render/    §4.3, §6: RenderOptions, scene emission and POV-Ray (pov/), images
    anim/      §5: the animation file, interpolated frames, dynamics, frames in parallel, video
    exchange/  .npz, .hair, .obj and USD out (and .npz in)
    cli/       the click command line: parses, calls, reports

``docs/architecture.md`` draws the map. Where the code follows a reading of the paper that
is not literal, it cites ``docs/paper-notes.md`` by note number.
"""

__version__ = "0.1.0"
