"""Benchmark animations: frames per minute for Plate 3, local pool and Dask.

Run by hand (`make bench`); prints a Markdown table for docs/benchmarks.md: 24 frames of
scenes/plate3.toml at 256×256, preview quality, with --jobs 1, --jobs 2, and Dask on a
LocalCluster of 2 workers, in the same run. Each run renders into a fresh folder.
"""

import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tsvpov.anim.keys import load_animation
from tsvpov.render.pov.template import resolve_template  # noqa: E402
from tsvpov.render.options import RenderOptions
from tsvpov.anim.frames import animate  # noqa: E402

SCENE = ROOT / "scenes" / "plate3.toml"
OPTIONS = RenderOptions(width=256, height=256, preview=True)


def main():
    anim = load_animation(SCENE)
    frames = list(range(1, 25))
    print(f"{len(frames)} frames of scenes/plate3.toml ({sum(p.hairs for p in anim.keys[0].hairstyle.patches):,} "
          f"hairs), 256x256, preview quality, {os.cpu_count()} cores\n")
    print("| executor | wall (s) | frames per minute | vs --jobs 1 |")
    print("|---|---:|---:|---:|")
    base = None
    for label, jobs, scheduler in (("local pool, --jobs 1", 1, None), ("local pool, --jobs 2", 2, None),
                                   ("Dask LocalCluster, 2 workers", 2, "local")):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            outcome = animate(anim, out, template=resolve_template("default"), frames=frames, options=OPTIONS,
                              jobs=jobs, scheduler=scheduler)
            wall = time.perf_counter() - t0
        assert not outcome.failed, outcome.failed
        fpm = len(frames) / wall * 60
        base = base or fpm
        print(f"| {label} | {wall:.1f} | {fpm:.1f} | {fpm / base:.2f}× |", flush=True)


if __name__ == "__main__":
    main()
