"""Benchmark a million strands: `tsvpov render scenes/long.toml --hairs 1000000 --width 2048
--height 2048`, in tiles on the local pool (the defaults), as a separate process.

Run by hand (not in `make bench`: about 35 minutes on 2 cores, and 22 GB of memory);
prints a Markdown table for docs/benchmarks.md: the wall time, each stage's seconds as the
render reports them, and the peak resident memory of the largest process of each kind
(tsvpov's own, and the largest POV-Ray), sampled every 0.5 s.
"""

import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ARGS = ["render", str(ROOT / "scenes" / "long.toml"), "--hairs", "1000000", "--width", "2048", "--height", "2048",
        "--limit", "samples=1e8"]


def processes():
    """{pid: (parent pid, command name, resident bytes)} of every process."""
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                head, tail = f.read().rsplit(")", 1)
            with open(f"/proc/{entry}/statm") as f:
                rss = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            continue
        out[int(entry)] = (int(tail.split()[1]), head.split("(", 1)[1], rss)
    return out


def main():
    with tempfile.TemporaryDirectory() as work:
        image = Path(work) / "million.png"
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "tsvpov", *ARGS, "-o", str(image)], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        peaks: dict[str, int] = {}
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(line.rstrip("\n") for line in proc.stdout))
        reader.start()
        while proc.poll() is None:
            table = processes()
            tree, todo = set(), [proc.pid]
            while todo:
                p = todo.pop()
                tree.add(p)
                todo += [q for q, (parent, _, _) in table.items() if parent == p]
            total = 0
            for p in tree:
                _, name, rss = table.get(p, (0, "", 0))
                kind = "POV-Ray (largest)" if "povray" in name else "tsvpov" if p == proc.pid else None
                total += rss
                if kind:
                    peaks[kind] = max(peaks.get(kind, 0), rss)
            peaks["all processes together"] = max(peaks.get("all processes together", 0), total)
            time.sleep(0.5)
        reader.join()
        wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit("\n".join(lines[-5:]) + f"\ntsvpov failed with status {proc.returncode}")
    summary = next(line for line in lines if line.startswith("wrote "))
    stages = {k: float(v) for k, v in re.findall(r"(model|shading|scene|POV-Ray) ([\d.]+) s", summary)}
    tiles = next((line.split("] ", 1)[1] for line in lines if re.search(r"\] \d+ tiles, ", line)), "whole")
    print(f"`long.toml`, 1,000,000 strands, 2048×2048, {tiles}: **{wall:.0f} s** wall\n")
    print("| stage | seconds | share of the wall time |")
    print("|---|---:|---:|")
    for name, key in (("model build", "model"), ("shading", "shading")):
        print(f"| {name} | {stages[key]:.0f} | {stages[key] / wall:.0%} |")
    rest = wall - stages["model"] - stages["shading"]
    print(f"| the tiles: scenes written and traced, two at a time | {rest:.0f} | {rest / wall:.0%} |")
    print(f"| (scenes written, summed over the tiles) | {stages['scene']:.0f} | |")
    print(f"| (POV-Ray, summed over the tiles) | {stages['POV-Ray']:.0f} | |")
    print("\n| process | peak resident memory (GiB) |\n|---|---:|")
    for kind, rss in peaks.items():
        print(f"| {kind} | {rss / 2**30:.2f} |")


if __name__ == "__main__":
    main()
