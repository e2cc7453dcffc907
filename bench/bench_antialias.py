"""Benchmark antialiasing: camera rays per pixel, POV-Ray parses and time, per --aa mode.

Run by hand (`make bench`); prints a Markdown table for docs/benchmarks.md. Plate 2 (4000 hairs) at
512×512, Kajiya-Kay shading, the default template: each mode renders through
`tsvpov.render.trace.render`, the rays per pixel come from POV-Ray's own statistics, and each
image is compared with a reference of 65 rays a pixel (``supersample`` with 8 × 8 more).
"""

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import OpenImageIO as oiio  # noqa: E402

from tsvpov.model.build import build  # noqa: E402
from tsvpov.style.hairstyle import load  # noqa: E402
from tsvpov.geometry.head import head_mesh  # noqa: E402
from tsvpov.render.still import render_groom  # noqa: E402
from tsvpov.render.pov import povray as pov  # noqa: E402
from tsvpov.render.pov.template import resolve_template  # noqa: E402
from tsvpov.render.options import RenderOptions

SCENE = ROOT / "scenes" / "plate2.toml"
SIZE = 512
MODES = [("off", 1), ("adaptive", 8), ("supersample", 8), ("supersample", 16), ("accumulate", 8)]


def main():
    style = load(SCENE)
    head = head_mesh(style.render.head)
    groom = build(style, head=head)
    template = resolve_template("default")
    print(f"POV-Ray {'.'.join(map(str, pov.find_povray().version))}, {os.cpu_count()} cores, Plate 2 "
          f"(4000 hairs, 304,000 segments), {SIZE}x{SIZE}, Kajiya-Kay shading\n")
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        reference = work / "reference.exr"
        render_groom(groom, style.render, reference, RenderOptions(width=SIZE, height=SIZE, aa="supersample",
                     samples=64), template=template, head=head)
        ref = oiio.ImageBuf(str(reference))
        print("| `--aa` | `--samples` | POV-Ray parses | camera rays per pixel | POV-Ray (s) | mean error against 64 rays |")
        print("|---|---:|---:|---:|---:|---:|")
        for mode, samples in MODES:
            options = RenderOptions(width=SIZE, height=SIZE, aa=mode, samples=samples)
            out = work / f"{mode}-{samples}.exr"
            times = render_groom(groom, style.render, out, options, template=template, head=head)
            error = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(out)), ref, 1.0, 1.0).meanerror
            print(f"| {mode} | {samples} | {options.passes} | {times['rays_per_pixel']:.2f} | {times['povray']:.1f} | "
                  f"{error:.4f} |", flush=True)


if __name__ == "__main__":
    main()
