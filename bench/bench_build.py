"""Benchmark the model: one comb pass and the full build, over hair counts.

Run by hand (`make bench`); it prints a Markdown table for docs/benchmarks.md. Each hair count runs
in its own interpreter so that its peak memory is its own. Times are the best of a few
repeats, measured inside the process; interpreter start-up and imports are reported apart.
"""

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "plate2.toml"  # one patch, 20×20×10, a 20-tooth comb
COUNTS = (1000, 4000, 16000, 64000)
REPEATS = 3

CHILD = r"""
import json, resource, sys, time
import numpy as np
from tsvpov.model.build import build, stage_rng
from tsvpov.model.comb import comb_particles
from tsvpov.style.hairstyle import load
from tsvpov.model.particles import initial_strands
from tsvpov.model.shell import Grid

style = load(sys.argv[1]).with_overrides(hairs=int(sys.argv[2]))
patch = style.patches[0]
grid = Grid(*style.resolution)
stu = initial_strands(patch.hairs, grid.M, rng=stage_rng(0, 0))
best_comb = best_build = float("inf")
for _ in range(int(sys.argv[3])):
    t0 = time.perf_counter()
    comb_particles(stu, patch.combs[0], grid, rng=stage_rng(0, 1))
    t1 = time.perf_counter()
    build(style)
    t2 = time.perf_counter()
    best_comb, best_build = min(best_comb, t1 - t0), min(best_build, t2 - t1)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(dict(comb=best_comb, build=best_build, peak_mb=peak)))
"""


def startup():
    """Interpreter start-up alone and with the model's imports, best of five."""
    def best(code):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True)
            times.append(time.perf_counter() - t0)
        return min(times)

    return best("pass"), best("import tsvpov.model.build, tsvpov.style.hairstyle, tsvpov.exchange.formats")


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, NumPy {numpy.__version__}"


def main():
    print(f"Machine: {machine()}")
    bare, imports = startup()
    print(f"Interpreter start-up: {bare * 1000:.0f} ms; with tsvpov's model imports: {imports * 1000:.0f} ms\n")
    print("| hairs | one comb pass (s) | full build (s) | build per 1k hairs (ms) | peak memory (MB) |")
    print("|---:|---:|---:|---:|---:|")
    for n in COUNTS:
        out = subprocess.run([sys.executable, "-c", CHILD, str(SCENE), str(n), str(REPEATS)],
                             check=True, capture_output=True, text=True)
        r = json.loads(out.stdout)
        print(f"| {n:,} | {r['comb']:.3f} | {r['build']:.3f} | {r['build'] / n * 1e6:.1f} | {r['peak_mb']:.0f} |",
              flush=True)
    print("\nFull build: initial hair, the comb pass, reconstruction (4 samples per particle "
          "interval) and shadow, for a 20-tooth comb on a 20×20×10 TSV (scenes/plate2.toml).")


if __name__ == "__main__":
    main()
