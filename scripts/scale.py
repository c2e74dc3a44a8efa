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


def build(k, n, m, out):
    logs = out + ".logs"
    cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "--output-filename", logs,
           "-np", str(k), VLF, "build", SCENE, "-n", str(n), "-m", str(m), "--threads", "1",
           "--reproducible", "--stats", "-o", out]
    start = time.time()
    p = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
    wall = time.time() - start
    # Each rank's output in its own file (mpirun's merged copy can split lines).
    ranks = [open(os.path.join(logs, "1", f"rank.{r}", "stderr")).read() for r in range(k)]
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{ranks[0]}")
    received = {}
    for text in ranks:
        for r, c, b in re.findall(r"rank (\d+) of \d+: cycle (\d+) received (\d+) bytes", text):
            received.setdefault(int(c), {})[int(r)] = int(b)
        # What the ranks exchanged before the first cycle (geometry, statics): "setup".
        for r, b in re.findall(r"rank (\d+) of \d+: setup received (\d+) bytes", text):
            received.setdefault("setup", {})[int(r)] = int(b)
    err = "".join(ranks)
    m_el = re.search(r"T-intersections, (\d+) elements", err)
    m_t = re.search(r"; (\d+) T-intersections", err)
    return wall, received, int(m_t.group(1)), int(m_el.group(1)), err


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
            wall, rec, tints, elems, err = build(k, a.n, a.m, os.path.join(d, f"s{k}.vlf"))
            if k == 1:
                alone = err
            base = base or wall
            total = sum(sum(v.values()) for v in rec.values())  # setup and cycles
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
        print("| n | m | ranks | elements E | specular slots S | exchanged slots R | directions D | cycle | measured (mean per rank) | model |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for n, m in [(a.n // 2, a.m), (a.n, a.m), (a.n, a.m + 4)]:
            for k in [2, 3]:
                _, rec, tints, elems, err = build(k, n, m, os.path.join(d, f"b{n}_{m}_{k}.vlf"))
                # Each rank's own specular values; every rank states R and D.
                slots = sum(int(x) for x in re.findall(r"(\d+) specular values;", err))
                # Each rank's own R_r (what it receives of the others' specular
                # values each cycle, point-to-point); R: their sum.
                exchanged = sum(int(x) for x in re.findall(r"(\d+) specular values exchanged", err))
                dirs = int(re.search(r"holds \d+ of (\d+) subfields", err).group(1))
                for c in ["setup"] + sorted(x for x in rec if x != "setup")[:3]:
                    meas = sum(rec[c].values()) / k
                    model = "-" if c == "setup" else f"{model_bytes(c, elems, exchanged, dirs, k):.0f}"
                    print(f"| {n} | {m} | {k} | {elems} | {slots} | {exchanged} | {dirs} | {c} | {meas:.0f} | {model} |")
                if (n, m, k) == (a.n, a.m, 2):
                    measured = (n, m, elems, slots, exchanged)
        extrapolate(*measured, alone)


def directions_and_tints(n, m):
    """The directions and estimated T-intersections `vlf build` states
    before refusing to start (--max-memory 1)."""
    with tempfile.TemporaryDirectory() as d:
        # Refused before anything is written.
        p = subprocess.run([VLF, "build", SCENE, "-n", str(n), "-m", str(m), "--max-memory", "1",
                            "-o", os.path.join(d, "never.vlf")], capture_output=True, text=True)
    g = re.search(r"\((\d+) directions\), about (\d+) T-intersections", p.stderr)
    return int(g.group(1)), int(g.group(2))


def extrapolate(n0, m0, e0, s0, r0, err):
    """The model at n = 2000, m = 32 on 16 and 64 nodes (docs/scale.md)."""
    d0, _ = directions_and_tints(n0, m0)
    d1, t1 = directions_and_tints(2000, 32)
    # One process's propagation seconds per exchanging cycle at (n0, m0), one thread
    # (`err` is that build's output).
    cycles = [float(x) for x in re.findall(r"cycle +\d+:.*\| ([0-9.]+) s", err)]
    work = sum(cycles[:-1]) / max(1, len(cycles) - 1)
    grow = (2000 / n0) ** 2 * d1 / d0
    e1 = e0 * (2000 / n0) ** 2
    s1 = s0 * grow
    r1 = r0 * grow
    bandwidth, latency, cores = 12.5e9, 2e-6, 32
    print(f"\n## Extrapolation to n = 2000, m = 32 ({d1} directions, about {t1:.3g} T-intersections)\n")
    print(f"From n = {n0}, m = {m0}: E = {e0} -> {e1:.3g} elements (n^2), S = {s0} -> {s1:.3g} "
          f"specular values and R = {r0} -> {r1:.3g} exchanged ones (n^2 x directions); "
          f"{work:.3f} s of propagation per cycle there on one "
          f"thread -> {work * grow:.0f} thread-seconds per cycle at n = 2000, m = 32.")
    print(f"Assumed: {bandwidth * 8 / 1e9:.0f} Gb/s per node, {latency * 1e6:.0f} us latency, "
          f"ring all-gather and all-to-all, {cores} cores per node, each node holding and "
          f"gathering an equal run of the directions (the gathers' sums are exact, so any "
          f"split gives the same field), the work spread evenly.\n")
    print("| nodes | received per node per cycle | exchange s per cycle | field held per node | compute s per cycle |")
    print("|---|---|---|---|---|")
    for k in [16, 64]:
        b = model_bytes(1, e1, r1, d1, k)
        # Four collectives a cycle (the gather's sums and totals, the
        # exchanged slots, the two books), each after its lengths, ring
        # algorithm.
        t_x = b / bandwidth + 8 * (k - 1) * latency
        bound = work * grow / (k * cores)
        held = t1 * 10.2 / k  # 10.2 bytes per T-intersection (the demo)
        print(f"| {k} | {b / 2**30:.2f} GiB | {t_x:.2f} | {held / 2**30:.0f} GiB | {bound:.1f} |")


def model_bytes(cycle, elements, exchanged, directions, k):
    """Mean bytes a rank receives in `cycle` of a smooth, sampled build
    (docs/scale.md): every piece is computed by one rank and all-gathered,
    so a rank receives (1 - 1/K) of each exchanged array on average, but
    the specular values, which each rank receives only of those its own
    sources read (`exchanged`: the sum over the ranks, 8 B each)."""
    share = (k - 1) / k
    # the books' per-subfield sums (2 x 24 B per subfield)
    common = 48 * directions
    specular = 8 * exchanged / k
    if cycle == 0:
        # and the sampled direct light (12 B per element)
        return share * (12 * elements + common) + specular
    # and the gather's exact sums: each rank adds its range of the elements'
    # (four 16-byte values each, all-to-all) and gathers the others' totals
    # (four 4-byte values each)
    return share * (80 * elements + common) + specular


if __name__ == "__main__":
    main()
