"""Benchmark scale: POV-Ray's cost per emitted segment, and the stages of a 100k-strand still.

Run by hand (`make bench`); prints Markdown tables for docs/benchmarks.md.

1. Plate 2 (4000 hairs, 304,000 segments, every sample written) as ``segments`` and as ``pieces``; POV-Ray
   renders each at 512×512 without antialiasing, and its peak memory (less that of the same
   scene with one hair) and parse time (best of 3) are divided by the segments emitted.
2. The long hair (`scenes/long.toml`) at 100,000 strands: the model build, the shading
   (fibre model, shadow from the three lights) and the emission for 1024×1024 (the default
   ``segments``, simplified at 0.25 px, hidden hair left out), in process.
3. The whole `tsvpov render` of that still at 1024×1024 with the defaults, its wall time and
   the peak of tsvpov's and POV-Ray's memory together (sampled every 0.1 s). ``--quick``
   leaves it out.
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

from tsvpov.model.build import build  # noqa: E402
from tsvpov.style.hairstyle import load  # noqa: E402
from tsvpov.geometry.head import head_mesh  # noqa: E402
from tsvpov.render.still import scene_setup, shade_groom  # noqa: E402
from tsvpov.render.pov import povray as pov  # noqa: E402
from tsvpov.render.pov.template import resolve_template  # noqa: E402
from tsvpov.render.trace import write_render_folder
from tsvpov.render.options import RenderOptions

PLATE2 = ROOT / "scenes" / "plate2.toml"
LONG = ROOT / "scenes" / "long.toml"


def tree_rss(pid):
    """Resident memory of a process and all its descendants, in bytes."""
    children, rss = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/statm") as f:
                rss[int(entry)] = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo += children.get(p, [])
    return total


def peak_run(command):
    """Run ``command``; its wall time (s) and the peak of its process tree's memory (bytes)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(command)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, tree_rss(proc.pid))
        time.sleep(0.1)
    if proc.returncode:
        raise SystemExit(f"{command[0]} failed with status {proc.returncode}")
    return time.perf_counter() - t0, peak


def povray_cost(folder):
    """POV-Ray's peak memory (KB) and parse time (s) for the scene in ``folder``."""
    out = subprocess.run(["/usr/bin/time", "-f", "%M", pov.find_povray().binary, f"+I{folder / 'scene.pov'}",
                          f"+O{folder / 'out.png'}", "+W512", "+H512", "-D", "-P", "-A", "+FN16"],
                         capture_output=True, text=True, cwd=folder)
    kb = int(out.stderr.strip().splitlines()[-1])
    m = re.search(r"Parse Time:.*\(\s*([\d.]+) seconds\)", out.stderr + out.stdout)
    return kb, float(m.group(1))


def write(style, groom, folder, strands, head, size=512):
    folder.mkdir()
    colors = shade_groom(groom, style.render, "kajiya-kay", shadow="tsv")
    t0 = time.perf_counter()
    write_render_folder(folder, groom, colors, scene_setup(style.render),
                        RenderOptions(width=size, height=size, strands=strands, simplify=0.0, cull=False),
                        template=resolve_template("default"), head=head)
    return time.perf_counter() - t0


def main(quick=False):
    print(f"POV-Ray {'.'.join(map(str, pov.find_povray().version))}, {os.cpu_count()} cores\n")
    style = load(PLATE2)
    head = head_mesh(style.render.head)
    groom = build(style, head=head)
    segments = int(((abs(groom.points[:, 1:] - groom.points[:, :-1]).sum(axis=-1)) > 0).sum())
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        one = style.with_overrides(hairs=1)
        write(one, build(one, head=head), work / "base", "segments", head)
        base, _ = povray_cost(work / "base")
        print("| Plate 2, 512×512, no AA | POV-Ray memory per segment (KB) | parse per segment (µs) |")
        print("|---|---:|---:|")
        for strands in ("segments", "pieces"):
            write(style, groom, work / strands, strands, head)
            runs = [povray_cost(work / strands) for _ in range(3)]  # parse times vary: best of 3
            kb, parse = max(r[0] for r in runs), min(r[1] for r in runs)
            print(f"| `--strands {strands}` | {(kb - base) / segments:.2f} | {parse / segments * 1e6:.2f} |", flush=True)

    style = load(LONG).with_overrides(hairs=100_000)
    t0 = time.perf_counter()
    groom = build(style, head=head)
    built = time.perf_counter() - t0
    t0 = time.perf_counter()
    colors = shade_groom(groom, style.render, head=head)
    shaded = time.perf_counter() - t0
    print(f"\n| `long.toml`, 100,000 strands, 1024×1024 | seconds |\n|---|---:|\n| model build | {built:.1f} |\n"
          f"| shading (fibre, shadow from 3 lights) | {shaded:.1f} |", flush=True)
    with tempfile.TemporaryDirectory() as work:
        folder = Path(work) / "long"
        folder.mkdir()
        t0 = time.perf_counter()
        write_render_folder(folder, groom, colors, scene_setup(style.render), RenderOptions(width=1024, height=1024),
                            template=resolve_template("default"), head=head)
        seconds = time.perf_counter() - t0
        include = folder / "tsv_hair.inc"
        with open(include) as f:
            sweeps = sum(line.startswith("sphere_sweep") for line in f)
        print(f"| scene emission ({sweeps:,} sweeps of {groom.n_strands * (groom.points.shape[1] - 1):,} segments, "
              f"{include.stat().st_size / 1e6:,.0f} MB) | {seconds:.1f} |", flush=True)
    del groom, colors
    if not quick:
        with tempfile.TemporaryDirectory() as work:
            wall, peak = peak_run([str(Path(sys.executable).parent / "tsvpov"), "render", str(LONG), "--hairs",
                                   "100000", "--width", "1024", "--height", "1024", "-o", str(Path(work) / "l.png"), "-q"])
            print(f"\nWhole still (`tsvpov render scenes/long.toml --hairs 100000 --width 1024 --height 1024`): "
                  f"{wall:.0f} s wall, peak memory of tsvpov and POV-Ray together {peak / 2**30:.2f} GiB")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
