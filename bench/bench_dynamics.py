"""Benchmark §5 dynamics: the simulation's cost per frame for scenes/swing.toml.

Run by hand (`make bench`); prints a Markdown table for the README. The boundary curves of
every patch are simulated over all 72 frames (in process, no checkpoints, nothing built or
rendered), three times; the best run counts.
"""

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tsvpov.animation import Interpolator, load_animation  # noqa: E402

SCENE = ROOT / "scenes" / "swing.toml"


def main():
    anim = load_animation(SCENE)
    frames = range(anim.first, anim.last + 1)
    best = None
    for _ in range(3):
        interpolator = Interpolator(anim)
        interpolator.simulated(anim.first)  # the head's grids and the first frame: set-up
        t0 = time.perf_counter()
        for number in frames:
            interpolator.simulated(number)
        wall = time.perf_counter() - t0
        best = wall if best is None else min(best, wall)
    sim, _ = interpolator._sim
    d = anim.dynamics
    steps = len(frames) * d.substeps
    print(f"scenes/swing.toml: {len(anim.keys[0].hairstyle.patches)} patches, {len(sim.x)} control points "
          f"({int(sim.free.sum())} free), {len(frames)} frames at {anim.fps:g} fps, {d.substeps} substeps of "
          f"{d.iterations} iterations a frame, {os.cpu_count()} cores\n")
    print("| work | ms per frame | substeps per second |")
    print("|---|---:|---:|")
    print(f"| boundary curves, collisions with the head | {1000 * best / len(frames):.1f} | {steps / best:,.0f} |")


if __name__ == "__main__":
    main()
