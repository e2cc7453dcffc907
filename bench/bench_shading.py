"""Benchmark shading: the light-aware shading stage with its loops compiled (Numba) and in NumPy.

Run by hand (`make bench`, or `python bench/bench_shading.py [--rounds N] [--before REF]`);
prints a Markdown table for docs/benchmarks.md.

The stage is what `tsvpov render` does between the model and the scene file, for the
fibre model with the shadow from the lights (`shade_groom`): the lights' opacity maps and
the sky's grid (side by side), the hair's shadow on the skin, and the fibre lobes of every
sample. It is timed in a process of its own for each scene, on the groom that process built
first, as a render would meet it: the first call pays for loading the compiled kernels from
their cache (compiling them, if the cache is cold), the second does not.

``before`` is the code at :data:`BEFORE` (24 December 2026, the same stage in NumPy), from a
git worktree made for the run. Each round runs every variant once, in turn, so that a
machine whose speed drifts slows them alike; the table gives each one's median over the
rounds, and the steps' shares of the first call from the progress messages.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "99f158d"
SCENES = [("bob.toml", None), ("long.toml", None), ("long.toml", 100_000)]

#: Run in a process of its own: ``python -c CHILD TREE SCENE HAIRS`` prints the seconds.
CHILD = r"""
import json, sys, time
tree, scene, hairs = sys.argv[1], sys.argv[2], sys.argv[3]
sys.path.insert(0, tree)
from tsvpov.style.hairstyle import load
from tsvpov.model.build import build
from tsvpov.geometry.head import head_mesh
from tsvpov.render.still import shade_groom
style = load(scene)
if hairs != "-":
    style = style.with_overrides(hairs=int(hairs))
groom = build(style)
head = head_mesh(style.render.head)
steps = {}
def step(message):
    now = time.perf_counter()
    for name in ("shadow maps", "the hair's shadow on the skin", "shading"):
        if message.startswith(name) and "%" not in message and name not in steps:
            steps[name] = now
times = []
for call in range(2):
    steps.clear()
    t = time.perf_counter()
    shade_groom(groom, style.render, head=head, progress=step if call == 0 else None)
    end = time.perf_counter()
    if call == 0:
        marks = [steps.get("shadow maps", t), steps.get("the hair's shadow on the skin", end), steps.get("shading", end), end]
        parts = [marks[1] - marks[0], marks[2] - marks[1], marks[3] - marks[2]]
    times.append(end - t)
print(json.dumps({"first": times[0], "second": times[1], "parts": parts, "strands": groom.n_strands}))
"""


def run(tree, scene, hairs):
    out = subprocess.run([sys.executable, "-c", CHILD, str(tree), str(tree / "scenes" / scene),
                          "-" if hairs is None else str(hairs)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(rounds=3, before=BEFORE):
    with tempfile.TemporaryDirectory() as work:
        old = Path(work) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(old), before],
                       check=True, capture_output=True)
        try:
            results = {}
            for r in range(rounds):
                for scene, hairs in SCENES:
                    for name, tree in ((f"NumPy ({before})", old), ("compiled", ROOT)):
                        got = run(tree, scene, hairs)
                        results.setdefault((scene, hairs, name), []).append(got)
                        print(f"round {r + 1}: {scene} {hairs or ''} {name}: {got['first']:.2f} s, "
                              f"then {got['second']:.2f} s", file=sys.stderr, flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False,
                           capture_output=True)
    print(f"| shading stage ({rounds} round{'s' * (rounds > 1)}) | strands | first call (s) | maps and sky | "
          "skin | fibre lobes | second call (s) | speed-up, first call |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for scene, hairs in SCENES:
        base = statistics.median(g["first"] for g in results[(scene, hairs, f"NumPy ({before})")])
        for name in (f"NumPy ({before})", "compiled"):
            runs = results[(scene, hairs, name)]
            first = statistics.median(g["first"] for g in runs)
            parts = [statistics.median(g["parts"][i] for g in runs) for i in range(3)]
            label = f"`{scene}`" + (f" ×{hairs:,}" if hairs else "") + f", {name}"
            print(f"| {label} | {runs[0]['strands']:,} | {first:.2f} | {parts[0]:.2f} | {parts[1]:.2f} | "
                  f"{parts[2]:.2f} | {statistics.median(g['second'] for g in runs):.2f} | {base / first:.2f}× |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--before", default=BEFORE)
    args = parser.parse_args()
    main(args.rounds, args.before)
