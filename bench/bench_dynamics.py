"""Benchmark §5 dynamics: the simulation's cost per frame for scenes/swing.toml.

Run by hand (`make bench`); prints a Markdown table for docs/benchmarks.md. The boundary curves of
every patch are simulated over all 72 frames (in process, no checkpoints, nothing built or
rendered), three times; the best run counts. Then the same with 10, 30, 100 and 300 free
hairs in every patch (100 to 3,000 in all, of 20 points each), whose rest shapes are made
once a key, to show how the cost grows with their number. The issue's target is 200 substeps
a second with 1,000.
"""

import os
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tsvpov.anim.interpolate import Interpolator
from tsvpov.anim.keys import load_animation

SCENE = ROOT / "scenes" / "swing.toml"


def simulate(anim):
    """Seconds (best of 3) for every frame's simulation, and the last Interpolator."""
    frames = range(anim.first, anim.last + 1)
    best = None
    for _ in range(3):
        interpolator = Interpolator(anim)
        interpolator.simulated(anim.first)  # the head's grids, the rest shapes, the first frame: set-up
        t0 = time.perf_counter()
        for number in frames:
            interpolator.simulated(number)
        wall = time.perf_counter() - t0
        best = wall if best is None else min(best, wall)
    return best, interpolator


def with_free_hairs(folder, count):
    text = re.sub(r"(?m)^hug = 0.04", f"hug = 0.04\nfree_hairs = {count}", (ROOT / "scenes" / "bob.toml").read_text())
    (folder / "bob.toml").write_text(text)
    (folder / "swing.toml").write_text(SCENE.read_text())
    return load_animation(folder / "swing.toml")


def main():
    anim = load_animation(SCENE)
    d = anim.dynamics
    frames = anim.last - anim.first + 1
    wall, interpolator = simulate(anim)
    sim, _ = interpolator._sim
    print(f"scenes/swing.toml: {len(anim.keys[0].hairstyle.patches)} patches, {len(sim.x)} control points "
          f"({int(sim.free.sum())} free), {frames} frames at {anim.fps:g} fps, {d.substeps} substeps of "
          f"{d.iterations} iterations a frame, {os.cpu_count()} cores\n")
    print("| work | particles | ms per frame | substeps per second |")
    print("|---|---:|---:|---:|")
    print(f"| boundary curves, collisions with the head | {len(sim.x)} | {1000 * wall / frames:.1f} | "
          f"{frames * d.substeps / wall:,.0f} |")
    for per_patch in (10, 30, 100, 300):
        with tempfile.TemporaryDirectory() as folder:
            free = with_free_hairs(Path(folder), per_patch)
            wall, interpolator = simulate(free)
            sim, _ = interpolator._sim
            hairs = per_patch * len(free.keys[0].hairstyle.patches)
            particles = len(sim.x) + sim.hairs.x[0].size
            print(f"| and {hairs:,} free hairs of {free.dynamics.free_points} points | {particles:,} | "
                  f"{1000 * wall / frames:.1f} | {frames * d.substeps / wall:,.0f} |")


if __name__ == "__main__":
    main()
