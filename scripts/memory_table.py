#!/usr/bin/env python3
"""The build's memory estimate against its measured peak, per scene.

For every scene in ../shared/scenes (or the files given), runs
`vlf build SCENE -n N -m M` and compares the estimate vlf prints before it
allocates anything ("needs about ...") with the peak resident set of the
whole process (getrusage of the child: rasterise, propagate and save).
Prints a Markdown table (docs/reliability.md) and exits 1 if any estimate
is more than 10% off.

    python3 scripts/memory_table.py [-n 300] [-m 16] [SCENE.xml ...]
"""
import argparse
import glob
import os
import re
import resource
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
UNITS = {"KiB": 1 << 10, "MiB": 1 << 20, "GiB": 1 << 30}


def peak_of_child(cmd):
    """Runs cmd; returns (stderr, peak RSS in bytes of that child alone)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        os.dup2(w, 2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.execvp(cmd[0], cmd)
    os.close(w)
    with os.fdopen(r) as f:
        err = f.read()
    _, status, usage = os.wait4(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{err}")
    return err, usage.ru_maxrss * 1024


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-n", type=int, default=300)
    ap.add_argument("-m", type=int, default=16)
    ap.add_argument("--vlf", default=os.path.join(ROOT, "target/release/vlf"))
    ap.add_argument("scenes", nargs="*")
    args = ap.parse_args()
    scenes = args.scenes or sorted(glob.glob(os.path.join(ROOT, "../shared/scenes/*.xml")))
    if not scenes:
        sys.exit("no scenes: give scene files or provide ../shared/scenes")
    print(f"| scene | n | m | T-intersections | estimate | measured peak | estimate / peak |")
    print("|---|---|---|---|---|---|---|")
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for scene in scenes:
            out = os.path.join(tmp, "f.vlf")
            cmd = [args.vlf, "build", scene, "-n", str(args.n), "-m", str(args.m), "-o", out, "--stats"]
            err, peak = peak_of_child(cmd)
            m = re.search(r"needs about ([\d.]+) (KiB|MiB|GiB)", err)
            t = re.search(r"T-intersections (\d+)", err)
            estimate = float(m.group(1)) * UNITS[m.group(2)]
            ratio = estimate / peak
            worst = max(worst, abs(ratio - 1.0))
            name = os.path.splitext(os.path.basename(scene))[0]
            print(
                f"| {name} | {args.n} | {args.m} | {int(t.group(1)):,} | {estimate / 2**20:.0f} MiB "
                f"| {peak / 2**20:.0f} MiB | {ratio:.3f} |",
                flush=True,
            )
    print(f"\nlargest error: {100 * worst:.1f}%")
    return 1 if worst > 0.10 else 0


if __name__ == "__main__":
    sys.exit(main())
