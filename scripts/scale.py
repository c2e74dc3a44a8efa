#!/usr/bin/env python3
"""Strong and weak scaling of `vlf build` over loopback MPI ranks, and the
bytes each rank receives per cycle (issue 16; docs/scale.md).

Builds the demo scene (scenes/paper_a_front.xml) with the `mpi` feature's
binary (cargo build --release --features mpi --bin vlf, done here), one
thread per rank (--threads 1), so K ranks use K cores. Prints markdown
tables and the model's extrapolation. Usage:

    python3 scripts/scale.py [--n 120] [--m 10] [--ranks 1,2,4]
"""
import argparse
import math
import os
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "scenes", "paper_a_front.xml")
VLF = os.path.join(ROOT, "target", "release", "vlf")
CHUNKS = 4  # the gather's fixed chunks (src/propagate.rs)


def build(k, n, m, out):
    cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(k), VLF,
           "build", SCENE, "-n", str(n), "-m", str(m), "--threads", "1",
           "--reproducible", "--stats", "-o", out]
    start = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.time() - start
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr}")
    err = p.stderr
    received = {}
    for r, c, b in re.findall(r"rank (\d+) of \d+: cycle (\d+) received (\d+) bytes", err):
        received.setdefault(int(c), {})[int(r)] = int(b)
    m_el = re.search(r"T-intersections, (\d+) elements", err)
    m_t = re.search(r"; (\d+) T-intersections", err)
    return wall, received, int(m_t.group(1)), int(m_el.group(1)), err


def slots_of(err):
    m = re.search(r"specular ([0-9.]+) (KiB|MiB|GiB|B)", err)
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=120)
    ap.add_argument("--m", type=int, default=10)
    ap.add_argument("--ranks", default="1,2,4")
    a = ap.parse_args()
    ranks = [int(x) for x in a.ranks.split(",")]
    subprocess.run(["cargo", "build", "--release", "--features", "mpi", "--bin", "vlf"],
                   cwd=ROOT, check=True)
    print(f"machine: {os.cpu_count()} cores; one thread per rank; scene paper_a_front\n")
    with tempfile.TemporaryDirectory() as d:
        print(f"## Strong scaling (n = {a.n}, m = {a.m})\n")
        print("| ranks | wall s | speed-up | bytes received per rank, all cycles (mean) |")
        print("|---|---|---|---|")
        base = None
        per_cycle = {}
        for k in ranks:
            wall, rec, tints, elems, _ = build(k, a.n, a.m, os.path.join(d, f"s{k}.vlf"))
            base = base or wall
            total = sum(sum(v.values()) for v in rec.values())
            mean = total / k if k > 1 else 0
            per_cycle[k] = rec
            print(f"| {k} | {wall:.1f} | {base / wall:.2f} | {mean / 2**20:.1f} MiB |")
        print(f"\n({tints} T-intersections, {elems} elements)\n")
        print("## Weak scaling (n grows as sqrt(ranks): the same T-intersections per rank)\n")
        print("| ranks | n | wall s | efficiency |")
        print("|---|---|---|---|")
        base = None
        for k in ranks:
            n = int(round(a.n * math.sqrt(k) / 2) * 2)
            wall, _, _, _, _ = build(k, n, a.m, os.path.join(d, f"w{k}.vlf"))
            base = base or wall
            print(f"| {k} | {n} | {wall:.1f} | {base / wall:.2f} |")
        print("\n## Bytes received per rank per cycle, measured against the model\n")
        print("| n | m | ranks | elements E | specular slots S | cycle | measured (mean per rank) | model |")
        print("|---|---|---|---|---|---|---|---|")
        for n, m in [(a.n // 2, a.m), (a.n, a.m), (a.n, a.m + 4)]:
            for k in [2, 3]:
                _, rec, tints, elems, err = build(k, n, m, os.path.join(d, f"b{n}_{m}_{k}.vlf"))
                slots = int(re.search(r"(\d+) specular values", err).group(1))
                for c in sorted(rec)[:3]:
                    meas = sum(rec[c].values()) / k
                    model = model_bytes(c, elems, slots, k)
                    print(f"| {n} | {m} | {k} | {elems} | {slots} | {c} | {meas:.0f} | {model:.0f} |")


def model_bytes(cycle, elements, slots, k):
    """Mean bytes a rank receives in `cycle` (see docs/scale.md)."""
    owned_chunks = [0] * k
    for c in range(CHUNKS):
        owned_chunks[min(c * k // CHUNKS, k - 1)] += 1
    length_words = 8 * (k - 1)
    spec = 6 * slots * (k - 1) / k + length_words
    if cycle == 0:
        # sampled direct light (12 B per element) and the specular pull
        return 12 * elements * (k - 1) / k + length_words + spec
    gather = 16 * elements * (CHUNKS - CHUNKS / k) + 2 * length_words
    return gather + spec


if __name__ == "__main__":
    main()
