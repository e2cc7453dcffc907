"""Benchmark Dask tiles: a 100,000-strand still in tiles on a Dask cluster over TCP.

Run by hand (`python bench/bench_dask_tiles.py`, about 30 minutes on 2 cores; not in `make
bench`); prints a Markdown table for docs/benchmarks.md.

A scheduler (`dask scheduler`) and one or two workers (`dask worker`, one thread each) are
started as processes of their own on this machine, listening on 127.0.0.1 over TCP. The
still is `tsvpov render scenes/long.toml --hairs 100000 --width 1024 --height 1024` with
``--scheduler tcp://…`` and ``--tiles N``, run as a separate process and timed whole. Each
image is compared with the same still rendered here without Dask (the default, in tiles on
the local threads): it must be the same picture. One tile is the whole image, which tsvpov
traces on the client rather than send it: that row is the still without Dask.

The last column projects the wall time on 16 such workers from this run's own figures:
the work that stays on the client (model, shading, and writing every tile's scene) plus one
tile's share of the POV-Ray time, as if each of 16 workers traced one of 16 tiles at once.
"""

import argparse
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from bench_scale import peak_run  # noqa: E402

TILES = (1, 2, 4, 8, 16)
WORKERS = (1, 2)
#: "wrote X (WxH) in T s: model M s, shading S s, scene E s, POV-Ray P s, …"
SUMMARY = re.compile(r"in ([\d.]+) s: model ([\d.]+) s, shading ([\d.]+) s, scene ([\d.]+) s, POV-Ray ([\d.]+) s")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def started(command, log):
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def render(command, out):
    """Time ``tsvpov render`` to ``out``; its wall time, peak memory and stage times."""
    log = out.with_suffix(".log")
    with open(log, "w") as f:
        t0 = time.perf_counter()
        proc = subprocess.run(command + ["-o", str(out)], stdout=f, stderr=subprocess.STDOUT)
        wall = time.perf_counter() - t0
    text = log.read_text()
    if proc.returncode:
        raise SystemExit(f"render failed ({proc.returncode}):\n{text[-2000:]}")
    m = SUMMARY.findall(text)[-1]
    return wall, dict(zip(("total", "model", "shading", "scene", "povray"), map(float, m)))


def difference(a, b):
    import OpenImageIO as oiio  # the render extra, installed with the benchmark's venv
    x = oiio.ImageBuf(str(a)).get_pixels(oiio.FLOAT)
    y = oiio.ImageBuf(str(b)).get_pixels(oiio.FLOAT)
    d = abs(x - y)
    return float(d.max()), float(d.mean())


def main(hairs=100_000, size=1024, tiles_tried=TILES):
    ARGS = ["render", str(ROOT / "scenes" / "long.toml"), "--hairs", str(hairs), "--width", str(size),
            "--height", str(size)]
    tsvpov = [str(Path(sys.executable).parent / "tsvpov")]
    dask = str(Path(sys.executable).parent / "dask")
    rows = []
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        local = work / "local.png"
        local_wall, _ = peak_run(tsvpov + ARGS + ["-q", "-o", str(local)])
        print(f"local (default tiles): {local_wall:.1f} s", file=sys.stderr, flush=True)
        for count in WORKERS:
            port = free_port()
            address = f"tcp://127.0.0.1:{port}"
            logs = open(work / f"cluster{count}.log", "w")
            cluster = [started([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                               logs)]
            time.sleep(3)
            cluster += [started([dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                 "--local-directory", str(work / f"w{count}-{i}")], logs) for i in range(count)]
            time.sleep(5)
            try:
                for tiles in tiles_tried:
                    out = work / f"t{tiles}-w{count}.png"
                    wall, stages = render(tsvpov + ARGS + ["--tiles", str(tiles), "--scheduler", address], out)
                    biggest, mean = difference(out, local)
                    client = stages["model"] + stages["shading"] + stages["scene"]
                    projected = client + stages["povray"] / 16 if tiles == 16 else None
                    rows.append((tiles, count, wall, stages, biggest, mean, projected))
                    print(f"{tiles} tiles, {count} worker(s): {wall:.1f} s {stages} max diff {biggest:.4f}",
                          file=sys.stderr, flush=True)
            finally:
                for p in cluster:
                    p.terminate()
                for p in cluster:
                    p.wait(timeout=30)
                logs.close()
    print(f"Local, the default tiles on this machine's threads: {local_wall:.1f} s.\n")
    print("| tiles | workers | wall (s) | model + shading (s) | scenes written (s) | POV-Ray, all tiles (s) | "
          "largest difference from the local image | mean difference | projected, 16 workers (s) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for tiles, count, wall, s, biggest, mean, projected in rows:
        label = "1 (whole: traced on the client, not sent)" if tiles == 1 else str(tiles)
        print(f"| {label} | {count} | {wall:.1f} | {s['model'] + s['shading']:.1f} | {s['scene']:.1f} | "
              f"{s['povray']:.1f} | {biggest:.4f} | {mean:.6f} | {'' if projected is None else f'{projected:.1f}'} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hairs", type=int, default=100_000)
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--tiles", type=int, nargs="+", default=list(TILES))
    args = parser.parse_args()
    main(args.hairs, args.size, tuple(args.tiles))
