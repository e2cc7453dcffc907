"""Benchmark `tsvpov look`: the design sheet of every bundled hairstyle, each as a separate
process timed whole (start-up included), best of 3.

Run by hand (`make bench`, or `python bench/bench_look.py`); prints a Markdown table for
docs/benchmarks.md. Issue 24's target: under 10 s each.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tsvpov.util.tomlfile import kind_of  # noqa: E402


def main(rounds=3):
    print("| hairstyle | patches | `tsvpov look` (s), best of 3 |")
    print("|---|---:|---:|")
    with tempfile.TemporaryDirectory() as work:
        for path in sorted((ROOT / "scenes").glob("*.toml")):
            if kind_of(path) != "hairstyle":
                continue
            best = float("inf")
            for _ in range(rounds):
                t0 = time.perf_counter()
                out = subprocess.run([sys.executable, "-m", "tsvpov", "look", str(path), "-o", f"{work}/sheet.png"],
                                     capture_output=True, text=True, check=True).stdout
                best = min(best, time.perf_counter() - t0)
            patches = out.split(": ")[1].split(" patch")[0] if ": " in out else "?"
            print(f"| `{path.name}` | {patches} | {best:.1f} |")


if __name__ == "__main__":
    main()
