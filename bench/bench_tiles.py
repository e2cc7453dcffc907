"""Benchmark tiles: a 100,000-strand still whole, in tiles, and by the code before tiles.

Run by hand (`make bench`, or `python bench/bench_tiles.py [--rounds N]`); prints a Markdown
table for docs/benchmarks.md. The still is `tsvpov render scenes/long.toml --hairs 100000
--width 1024 --height 1024` (the defaults otherwise), run as a separate process and timed
whole; the peak is that of its process tree's resident memory together (tsvpov and every
POV-Ray), sampled every 0.1 s.

Each round runs every variant once, in turn, so that a machine whose speed drifts (a
shared one) slows them alike; the table gives each variant's median over the rounds:

* ``before tiles``: the code at :data:`BEFORE` (17 December 2026, before
  the fibre model, the hair's shadow on the skin and tiles), from a git worktree made for
  the run, rendering its own `long.toml`;
* ``--tiles 1``: this code, the image whole;
* the default (``--tiles auto``: 8 tiles on 2 cores), and ``--tiles 16``.
"""

import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from bench_scale import peak_run  # noqa: E402

BEFORE = "9836cd9"
ARGS = ["render", str(ROOT / "scenes" / "long.toml"), "--hairs", "100000", "--width", "1024", "--height", "1024", "-q"]


def main(rounds=1):
    python = sys.executable
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        before = work / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(before), BEFORE],
                       check=True, capture_output=True)
        try:
            # its own long.toml: this one has hairstyle keys newer than that code
            run_before = [python, "-c", f"import sys, runpy; sys.path.insert(0, {str(before)!r}); "
                                        "runpy.run_module('tsvpov', run_name='__main__')"]
            variants = {
                f"before tiles ({BEFORE})": run_before + [a.replace(str(ROOT), str(before)) for a in ARGS],
                "`--tiles 1`": [python, "-m", "tsvpov"] + ARGS + ["--tiles", "1"],
                "default (`--tiles auto`)": [python, "-m", "tsvpov"] + ARGS,
                "`--tiles 16`": [python, "-m", "tsvpov"] + ARGS + ["--tiles", "16"],
            }
            results = {name: [] for name in variants}
            for r in range(rounds):
                for name, command in variants.items():
                    results[name].append(peak_run(command + ["-o", str(work / f"{r}.png")]))
                    print(f"round {r + 1}: {name}: {results[name][-1][0]:.1f} s", file=sys.stderr, flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before)], check=False,
                           capture_output=True)
    base = statistics.median(t for t, _ in results[f"before tiles ({BEFORE})"])
    whole = statistics.median(t for t, _ in results["`--tiles 1`"])
    print(f"| `long.toml`, 100,000 strands, 1024×1024 ({rounds} round{'s' * (rounds > 1)}) | wall (s) | "
          "vs before | vs `--tiles 1` | peak memory, all processes (GiB) |")
    print("|---|---:|---:|---:|---:|")
    for name, runs in results.items():
        wall = statistics.median(t for t, _ in runs)
        peak = max(p for _, p in runs)
        print(f"| {name} | {wall:.1f} | {wall / base:.2f} | {whole / wall:.2f}× | {peak / 2**30:.2f} |")


if __name__ == "__main__":
    main(rounds=int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 1)
