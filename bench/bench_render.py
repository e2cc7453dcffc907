"""Benchmark rendering: emission, POV-Ray parse and trace, for both strand forms.

Run by hand (`make bench`); prints Markdown tables for docs/benchmarks.md. For Plate 2 (4000 hairs)
and 7000 hairs at 512×512 with adaptive antialiasing, the same strands are emitted as one
2-point sweep per segment (the default) and as one b_spline sweep per strand, rendered, and
compared with OpenImageIO. Then the wall time of a whole `tsvpov render` of Plate 2.
The b_spline renders take several minutes each.
"""

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import OpenImageIO as oiio  # noqa: E402

from tsvpov.model.build import build  # noqa: E402
from tsvpov.style.hairstyle import load  # noqa: E402
from tsvpov.geometry.head import head_mesh  # noqa: E402
from tsvpov.render.still import scene_setup, shade_groom  # noqa: E402
from tsvpov.render.pov import povray as pov  # noqa: E402
from tsvpov.render.pov.template import resolve_template  # noqa: E402
from tsvpov.render.trace import write_render_folder
from tsvpov.render.options import RenderOptions

SCENE = ROOT / "scenes" / "plate2.toml"
SIZE = 512


def seconds(log, what):
    m = re.search(rf"{what} Time:.*\(\s*([\d.]+) seconds\)", log)
    return float(m.group(1)) if m else float("nan")


def one(style, groom, strands, work):
    folder = Path(work) / strands
    folder.mkdir()
    t0 = time.perf_counter()
    colors = shade_groom(groom, style.render, "kajiya-kay")
    write_render_folder(folder, groom, colors, scene_setup(style.render), RenderOptions(width=SIZE, height=SIZE,
                        strands=strands), template=resolve_template("default"), head=head_mesh(style.render.head))
    emit = time.perf_counter() - t0
    size = (folder / "tsv_hair.inc").stat().st_size / 1e6
    t0 = time.perf_counter()
    log = pov.run_povray(pov.find_povray(), folder / "scene.pov", folder / "out.png", width=SIZE, height=SIZE,
                     threads=os.cpu_count() or 1, antialias=pov.ADAPTIVE_AA)
    wall = time.perf_counter() - t0
    return dict(emit=emit, mb=size, parse=seconds(log, "Parse"), trace=seconds(log, "Trace"), wall=wall,
                image=folder / "out.png")


def main():
    print(f"POV-Ray {'.'.join(map(str, pov.find_povray().version))}, {os.cpu_count()} cores, "
          f"{SIZE}x{SIZE}, +A0.3 +AM2 +R3, Kajiya-Kay shading, default template\n")
    print("| hairs | strands | emission (s) | include (MB) | POV-Ray parse (s) | trace (s) | POV-Ray wall (s) |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    diffs = []
    for hairs in (4000, 7000):
        style = load(SCENE).with_overrides(hairs=hairs)
        groom = build(style)
        with tempfile.TemporaryDirectory() as work:
            rows = {form: one(style, groom, form, work) for form in ("segments", "smooth")}
            for form, r in rows.items():
                print(f"| {hairs:,} | {form} | {r['emit']:.2f} | {r['mb']:.1f} | {r['parse']:.1f} | "
                      f"{r['trace']:.1f} | {r['wall']:.1f} |", flush=True)
            a, b = (oiio.ImageBuf(str(rows[f]["image"])) for f in ("segments", "smooth"))
            speed = (rows["smooth"]["wall"] + rows["smooth"]["emit"]) / (rows["segments"]["wall"] + rows["segments"]["emit"])
            # Per pixel, and as a viewer sees the whole picture: a 4× smaller copy averages away
            # strands that sit a pixel apart in the two forms.
            small = oiio.ROI(0, SIZE // 4, 0, SIZE // 4, 0, 1, 0, 3)
            full = oiio.ImageBufAlgo.compare(a, b, 0.016, 0.016)
            quarter = oiio.ImageBufAlgo.compare(oiio.ImageBufAlgo.resize(a, roi=small),
                                                oiio.ImageBufAlgo.resize(b, roi=small), 0.016, 0.016)
            diffs.append((hairs, speed, full, quarter))
    print("\n| hairs | segments faster by | mean error | pixels off by > 0.016 | mean error, 4× smaller | "
          "pixels off by > 0.016, 4× smaller |")
    print("|---:|---:|---:|---:|---:|---:|")
    n_full, n_small = SIZE * SIZE, (SIZE // 4) ** 2
    for hairs, speed, full, quarter in diffs:
        print(f"| {hairs:,} | {speed:.0f}× | {full.meanerror:.4f} | {full.nfail / n_full:.1%} | "
              f"{quarter.meanerror:.4f} | {quarter.nfail / n_small:.1%} |")
    with tempfile.TemporaryDirectory() as work:
        t0 = time.perf_counter()
        subprocess.run([str(Path(sys.executable).parent / "tsvpov"), "render", str(SCENE), "-o",
                        str(Path(work) / "plate2.png"), "-q", "--aa", "adaptive"], check=True)
        print(f"\nWhole still, `tsvpov render scenes/plate2.toml -o plate2.png --aa adaptive` (512×512): "
              f"{time.perf_counter() - t0:.1f} s wall, interpreter start-up included.")


if __name__ == "__main__":
    main()
