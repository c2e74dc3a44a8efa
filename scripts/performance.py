#!/usr/bin/env python3
"""Performance of vlf against issue 5's targets and the paper's figures.

Measures, on the demo scene ../shared/scenes/paper_a_front.xml (the built-in
demo), at n=300 m=16:
  - build wall time and peak resident memory (/usr/bin/time -v), the engine's
    own --stats (phases, cycles, T-intersections, bytes per T-intersection),
  - the field file's size, its load time, and the 300x300 frame time with
    interpolated and nearest reconstruction (`vlf render --stats --frames 20`,
    best of 3 runs, REPEATS), and the interpolated frame's FLIP against the reference;
then how build time and memory grow with n (100, 200, 300 at m=16) and with m
(8, 12, 16 at n=300); the paper's Figure 1(c) setting n=1000 m=8 (SKIP_BIG=1
skips it); frame time against scene complexity (the demo box with 1 small
sphere and with 1000 small spheres on a grid, Mitsuba XML written by this
script, both built at n=200 m=12); and Mitsuba 3's FLIP-against-time curve
(scripts/mitsuba_curve.py) for the headline ratio: the time Mitsuba needs to
reach vlf's FLIP on the same view against vlf's frame time, and how many
views pay back the build. Writes docs/performance.md and
docs/images/performance/{results,mitsuba_curve}.json.

    python3 scripts/performance.py             # everything (tens of minutes on 2 cores)
    SKIP_BIG=1 python3 scripts/performance.py  # without n=1000 m=8

Environment (all optional): SKIP_BIG=1, SKIP_MITSUBA=1 (reuse
docs/images/performance/mitsuba_curve.json if there, else the figures in
../shared/tools/README.md), SETTING=300x16, N_SWEEP=100,200,300,
M_SWEEP=8,12,16, HEAD_BUILDS=2 (builds of the headline setting, the faster
counts), BIG=1000x8, BIG_TIMEOUT=1800 (seconds), COMPLEX=200x12,
COMPLEX_REPEATS=9 (rounds of the two complexity scenes' runs, taken in
turn), PROFILE_FRAMES=400 (frames of each profiled, with perf where it is
installed; SKIP_PROFILE=1 skips it), SKIP_CACHEGRIND=1 (skips counting the
complexity frames with valgrind's cachegrind, run where it is installed), FRAMES=20, REPEATS=3, VLF=path (else cargo build --release), NO_CARGO=1,
WORK=/tmp/vlf-performance, DOC_ONLY=1 (rewrite the doc from results.json).

Against the denoised path tracer on every public scene (issue 18 point 5):
scripts/headline.py, run at the end of a full run (SKIP_HEADLINE=1 skips it)
or alone with HEADLINE_ONLY=1, which updates only its section of the doc and
docs/images/performance/headline.json (its environment: see its docstring).
"""

import datetime
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_common import error_line  # noqa: E402

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SHARED = "../shared"
SCENE = "../shared/scenes/paper_a_front.xml"
REF = "../shared/refs/paper_a_front.exr"
IMG_DIR = "docs/images/performance"
DOC = "docs/performance.md"
RESULTS = os.path.join(IMG_DIR, "results.json")
MITSUBA_JSON = os.path.join(IMG_DIR, "mitsuba_curve.json")
GB = 1e9  # targets in GB / MB are read as powers of ten
MB = 1e6


def log(msg):
    print("[performance %s] %s" % (time.strftime("%H:%M:%S"), msg), flush=True)


def env_setting(name, default):
    n, m = os.environ.get(name, default).lower().split("x")
    return int(n), int(m)


def env_list(name, default):
    return [int(x) for x in os.environ.get(name, default).split(",")]


def sh(cmd):
    return subprocess.run(cmd, shell=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True).stdout.strip()


def vlf_binary(work):
    """The vlf binary, copied into `work` so that a rebuild by someone else mid-run cannot change it."""
    if os.environ.get("VLF"):
        src = os.path.abspath(os.environ["VLF"])
    else:
        src = os.path.join(REPO, "target", "release", "vlf")
        if not os.environ.get("NO_CARGO"):
            log("cargo build --release")
            if subprocess.run(["cargo", "build", "--release", "--quiet"]).returncode != 0:
                if not os.path.exists(src):
                    sys.exit("cargo build --release failed and there is no target/release/vlf")
                log("cargo build --release FAILED: using the existing target/release/vlf")
    dst = os.path.join(work, "vlf")
    shutil.copy2(src, dst)
    return dst


def timed(cmd, logfile, timeout=None):
    """Run cmd under /usr/bin/time -v. Returns dict: rc, out, wall, rss_kib, timed_out."""
    full = ["/usr/bin/time", "-v"] + cmd
    p = subprocess.Popen(full, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t0 = time.monotonic()
    timed_out = False
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        # kill vlf (the child of time) so that time still reports its peak memory
        try:
            with open("/proc/%d/task/%d/children" % (p.pid, p.pid)) as f:
                for c in f.read().split():
                    os.kill(int(c), signal.SIGKILL)
        except OSError:
            p.kill()
        out, _ = p.communicate()
    wall = time.monotonic() - t0
    with open(logfile, "w") as f:
        f.write(" ".join(cmd) + "\n" + out)
    r = {"rc": p.returncode, "out": out, "wall": wall, "rss_kib": None, "timed_out": timed_out}
    m = re.search(r"Elapsed \(wall clock\) time.*?: (?:(\d+):)?(\d+):([\d.]+)", out)
    if m:
        r["wall"] = int(m.group(1) or 0) * 3600 + int(m.group(2)) * 60 + float(m.group(3))
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", out)
    if m:
        r["rss_kib"] = int(m.group(1))
    return r


def size_bytes(s):
    m = re.match(r"([\d.]+)\s*([KMGT]?i?B)", s)
    if not m:
        return None
    mult = {"B": 1, "KiB": 1024, "MiB": 1024 ** 2, "GiB": 1024 ** 3, "TiB": 1024 ** 4,
            "KB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12}.get(m.group(2), 1)
    return float(m.group(1)) * mult


def parse_build(out):
    d = {}
    pats = {
        "engine_total_s": r"built in ([\d.]+) s",
        "rasterise_s": r"rasterise \+ link ([\d.]+) s",
        "propagate_s": r"propagate ([\d.]+) s",
        "cycles": r"\((\d+) cycles\)",
        "rays": r"\brays[ :=]+(\d+)",
        "t_intersections": r"T-intersections[ :=]+(\d+)",
        "elements": r"elements[ :=]+(\d+)",
        "bytes_per_t": r"([\d.]+) bytes per T-intersection",
        "saved_s": r"saved in ([\d.]+) s",
    }
    for k, p in pats.items():
        m = re.search(p, out)
        if m:
            d[k] = float(m.group(1)) if "." in m.group(1) else int(m.group(1))
    m = re.search(r"\bfield ([\d.]+ ?[KMGT]i?B)", out)
    if m:
        d["field_mem_bytes"] = size_bytes(m.group(1))
    m = re.search(r"peak resident ([\d.]+ ?[KMGT]i?B)", out)
    if m:
        d["engine_peak_bytes"] = size_bytes(m.group(1))
    d["cycle_s"] = [float(x) for x in re.findall(r"^cycle\s+\d+:.*\|\s*([\d.]+) s\s*$", out, re.M)]
    d["stats_lines"] = [l for l in out.splitlines()
                        if re.match(r"\s*(field:|built in|stats:|memory by part:|saved in|wrote )", l)]
    return d


def build(vlf, scene, n, m, work, tag, timeout=None):
    field = os.path.join(work, tag + ".vlf")
    log("build %s n=%d m=%d" % (os.path.basename(scene), n, m))
    r = timed([vlf, "build", scene, "-n", str(n), "-m", str(m), "-o", field, "--stats"],
              os.path.join(work, tag + ".build.log"), timeout)
    b = {"n": n, "m": m, "rc": r["rc"], "wall_s": r["wall"], "rss_kib": r["rss_kib"], "timed_out": r["timed_out"],
         "field": field}
    b.update(parse_build(r["out"]))
    b["file_bytes"] = os.path.getsize(field) if os.path.exists(field) and r["rc"] == 0 else None
    if r["rc"] != 0:
        out = "\n".join(l for l in r["out"].splitlines() if not l.startswith("\t"))  # drop time -v's report
        b["error"] = "timed out after %.0f s" % r["wall"] if r["timed_out"] else error_line(out, r["rc"])
        log("  FAILED: %s" % b["error"])
    else:
        log("  %.1f s wall, peak %.0f MiB, file %.0f MiB" % (r["wall"], (r["rss_kib"] or 0) / 1024,
                                                          (b["file_bytes"] or 0) / 2 ** 20))
    return b


def render_stats(vlf, field, mode, work, tag, frames, out_img=None, extra=()):
    out_img = out_img or os.path.join(work, tag + ".png")
    r = timed([vlf, "render", field, "-o", out_img, "--view", "0", "--width", "300", "--height", "300",
               "--reconstruction", mode, "--stats", "--frames", str(frames)] + list(extra),
              os.path.join(work, tag + ".render.log"))
    d = {"rc": r["rc"], "wall_s": r["wall"], "rss_kib": r["rss_kib"], "mode": mode}
    m = re.search(r"^load:\s*([\d.]+)\s*(ms|s)\b", r["out"], re.M)
    if m:
        d["load_s"] = float(m.group(1)) / (1000 if m.group(2) == "ms" else 1)
    m = re.search(r"^frame:\s*([\d.]+)\s*ms", r["out"], re.M)
    if m:
        d["frame_ms"] = float(m.group(1))
    m = re.search(r"^first frame:\s*([\d.]+)\s*ms", r["out"], re.M)
    if m:
        d["first_frame_ms"] = float(m.group(1))
    m = re.search(r"^marches per frame:\s*(\d+)\s*\((\d+) of (\d+) pixels.*per march:\s*([\d.]+) cells,\s*([\d.]+) "
                  r"samples read,\s*([\d.]+) met exactly", r["out"], re.M)
    if m:
        d["marches"] = {"per_frame": int(m.group(1)), "met_pixels": int(m.group(2)), "pixels": int(m.group(3)),
                        "cells": float(m.group(4)), "samples": float(m.group(5)), "tests": float(m.group(6))}
        among = re.search(r"([\d.]+) primitives met exactly per pixel between anchors", m.group(0))
        if among:
            d["marches"]["among"] = float(among.group(1))
    d["stats_lines"] = [l for l in r["out"].splitlines()
                        if re.match(r"\s*(load|first frame|frame|marches|field in|peak)", l)]
    if r["rc"] != 0:
        d["error"] = error_line(r["out"], r["rc"])
    return d


def best_of(runs):
    """The run with the lowest frame time (else the last), with every run's frame time and load listed."""
    ok = [x for x in runs if "frame_ms" in x]
    best = min(ok, key=lambda x: x["frame_ms"]) if ok else runs[-1]
    best["all_frame_ms"] = [x.get("frame_ms") for x in runs]
    best["all_load_s"] = [x.get("load_s") for x in runs]
    return best


def best_render(vlf, field, mode, work, tag, frames, repeats=None, out_img=None):
    """Best (lowest frame time) of `repeats` runs (REPEATS, default 3); loads reported from the same run."""
    repeats = repeats or int(os.environ.get("REPEATS", "3"))
    runs = [render_stats(vlf, field, mode, work, "%s_%d" % (tag, i), frames, out_img) for i in range(repeats)]
    best = best_of(runs)
    log("  render %-12s frame %s ms (runs %s), load %s s" % (
        mode, best.get("frame_ms"), best["all_frame_ms"], best.get("load_s")))
    return best


def profile(vlf, field, work, name, frames, hz=2000):
    """Samples of `perf record -e cpu-clock` over one thread rendering `frames` frames: per function, its
    self time in ms per frame (the load's functions included, spread over the frames)."""
    data = os.path.join(work, name + ".perf.data")
    cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(hz), "-o", data, "--", vlf, "render", field, "-o",
           os.path.join(work, name + "_profile.png"), "--view", "0", "--width", "300", "--height", "300",
           "--threads", "1", "--stats", "--frames", str(frames)]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    m = re.search(r"^frame:\s*([\d.]+)\s*ms", p.stdout, re.M)
    if p.returncode != 0 or not m:
        return {"error": error_line(p.stdout, p.returncode)}
    rep = subprocess.run(["perf", "report", "-i", data, "--no-children", "-n", "--sort", "symbol", "--stdio"],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout
    symbols = {}
    for line in rep.splitlines():
        r = re.match(r"\s*[\d.]+%\s+(\d+)\s+\[[.k]\]\s+(.*\S)", line)
        if r:
            # (the report's further columns follow the name after two spaces)
            name = re.split(r"\s{2,}", r.group(2))[0]
            symbols[name] = symbols.get(name, 0.0) + int(r.group(1)) / hz / frames * 1000
    try:
        os.remove(data)
    except OSError:
        pass
    return {"frames": frames, "hz": hz, "frame_ms": float(m.group(1)), "ms_per_frame": symbols}


# The complexity section's frames: (key, reconstruction, extra arguments).
COMPLEXITY_MODES = (("interpolated", "interpolated", ()), ("nearest", "nearest", ()),
                    ("marched", "interpolated", ("--march-every-pixel",)))


def simulate(vlf, field, work, name, frames=10):
    """Per-frame counts from `valgrind --tool=cachegrind` (branch and cache simulation, one thread, a 48 KiB
    L1 and 2 MiB last-level cache): a run of `frames` frames less a run of none, divided by `frames`."""
    procs = {}
    for n in (0, frames):
        out = os.path.join(work, "%s_cg_%d.out" % (name, n))
        procs[n] = (out, subprocess.Popen(
            ["valgrind", "--tool=cachegrind", "--cache-sim=yes", "--branch-sim=yes", "--D1=49152,12,64",
             "--LL=2097152,16,64", "--cachegrind-out-file=" + out, vlf, "render", field, "-o",
             os.path.join(work, "%s_cg_%d.png" % (name, n)), "--view", "0", "--width", "300", "--height", "300",
             "--threads", "1", "--stats", "--frames", str(n)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    totals = {}
    for n, (out, p) in procs.items():
        if p.wait() != 0:
            return {"error": "cachegrind exited with %d" % p.returncode}
        events = summary = None
        with open(out) as f:
            for line in f:
                if line.startswith("events:"):
                    events = line.split()[1:]
                elif line.startswith("summary:"):
                    summary = [int(v) for v in line.split()[1:]]
        os.remove(out)
        if not events or not summary:
            return {"error": "no cachegrind summary"}
        totals[n] = dict(zip(events, summary))
    return {k: (totals[frames][k] - totals[0][k]) / frames for k in ("Ir", "Bcm", "D1mr", "DLmr")}


def compare(vlf, img):
    out = sh("%s compare %s %s" % (vlf, REF, img))
    m = re.search(r"rmse=(\S+)\s+relmse=(\S+)\s+flip=(\S+)", out.splitlines()[-1] if out else "")
    return {"rmse": float(m.group(1)), "relmse": float(m.group(2)), "flip": float(m.group(3))} if m else None


def drop(b):
    try:
        os.remove(b["field"])
    except OSError:
        pass


def complexity_scenes(work):
    """The demo box with its light, with 1 small sphere and with 1000 on a 10x10x10 grid."""
    tree = ET.parse(SCENE)
    root = tree.getroot()
    for sh_ in list(root.findall("shape")):
        if sh_.get("type") == "sphere" and sh_.find("emitter") is None:
            root.remove(sh_)
    sensor = root.find("sensor")
    idx = list(root).index(sensor) if sensor is not None else len(root)
    radius = 0.035

    def sphere(x, y, z):
        e = ET.Element("shape", {"type": "sphere"})
        ET.SubElement(e, "point", {"name": "center", "x": "%.4f" % x, "y": "%.4f" % y, "z": "%.4f" % z})
        ET.SubElement(e, "float", {"name": "radius", "value": str(radius)})
        b = ET.SubElement(e, "bsdf", {"type": "diffuse"})
        ET.SubElement(b, "rgb", {"name": "reflectance", "value": "0.5,0.5,0.9"})
        return e

    # grid: x, z in [-0.8, 0.8], y in [-0.8, 0.3] (below the light at y = 0.55, r = 0.12)
    lin = lambda a, b, k: [a + (b - a) * i / (k - 1) for i in range(k)]
    grid = [(x, y, z) for x in lin(-0.8, 0.8, 10) for y in lin(-0.8, 0.3, 10) for z in lin(-0.8, 0.8, 10)]
    paths = {}
    for name, spheres in (("spheres_1", [(0.0, -0.25, 0.0)]), ("spheres_1000", grid)):
        t = ET.ElementTree(ET.fromstring(ET.tostring(root)))
        r = t.getroot()
        for k, c in enumerate(spheres):
            r.insert(idx + k, sphere(*c))
        p = os.path.join(work, name + ".xml")
        t.write(p)
        paths[name] = (p, len(spheres))
    return paths


def paper_figures():
    """The paper's own figures, read from its text (section 5)."""
    f = {"source": "../shared/paper/virtual-light-fields.txt"}
    try:
        t = open(os.path.join(SHARED, "paper", "virtual-light-fields.txt")).read()
    except OSError:
        t = ""
    pats = {
        "a_minutes": r"just over (\d+) minutes",
        "a_machine": r"minutes on an? ([A-Za-z0-9 ]+?),",
        "a_gb": r"used about ([\d.]+) ?Gb memory!",
        "a_image_s": r"Each image took about ([\d.]+) seconds",
        "c_hours": r"took ([\d.]+) hours to converge",
        "c_gb": r"hours to converge, and used about ([\d.]+) ?Gb",
    }
    for k, p in pats.items():
        m = re.search(p, t)
        f[k] = (m.group(1) if k == "a_machine" else float(m.group(1))) if m else None
    return f


def readme_mitsuba():
    """Mitsuba 3's curve as given in ../shared/tools/README.md (fallback)."""
    try:
        t = open(os.path.join(SHARED, "tools", "README.md")).read()
    except OSError:
        return []
    m = re.search(r"For scale, Mitsuba 3 itself(.*?)(?:\n\n|$)", t, re.S)
    if not m:
        return []
    pts = re.findall(r"([\d.]+) at (\d+) spp \(([\d.]+) s\)", m.group(1))
    return [{"spp": int(s), "seconds": float(sec), "flip": float(fl)} for fl, s, sec in pts]


def time_to_reach(points, flip):
    """Seconds Mitsuba needs to reach `flip`, interpolating log(time) against log(FLIP).
    Returns (seconds, kind) with kind 'interpolated', 'at most' or 'more than'."""
    pts = sorted([p for p in points if p.get("flip") is not None], key=lambda p: p["seconds"])
    if not pts:
        return None, None
    if pts[0]["flip"] <= flip:
        return pts[0]["seconds"], "at most"
    for a, b in zip(pts, pts[1:]):
        if b["flip"] <= flip < a["flip"]:
            u = (math.log(flip) - math.log(a["flip"])) / (math.log(b["flip"]) - math.log(a["flip"]))
            return math.exp(math.log(a["seconds"]) + u * (math.log(b["seconds"]) - math.log(a["seconds"]))), \
                "interpolated"
    return pts[-1]["seconds"], "more than"


def main():
    os.chdir(REPO)
    if os.environ.get("HEADLINE_ONLY"):
        import headline
        headline.main()
        return
    if os.environ.get("DOC_ONLY"):
        with open(RESULTS) as f:
            write_doc(json.load(f))
        log("wrote %s from %s" % (DOC, RESULTS))
        return
    work = os.environ.get("WORK", "/tmp/vlf-performance")
    os.makedirs(work, exist_ok=True)
    os.makedirs(IMG_DIR, exist_ok=True)
    frames = int(os.environ.get("FRAMES", "20"))
    N, M = env_setting("SETTING", "300x16")
    vlf = vlf_binary(work)
    started = time.monotonic()
    res = {
        "date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
        "git": os.environ.get("VLF_DESC") or sh("git describe --always --dirty"),
        "nproc": sh("nproc"),
        "lscpu": sh("lscpu | head"),
        "free": subprocess.run(["free", "-h"], stdout=subprocess.PIPE, text=True).stdout.rstrip(),
        "loadavg_start": os.getloadavg()[0],
        "setting": [N, M],
        "frames": frames,
        "repeats": int(os.environ.get("REPEATS", "3")),
        "paper": paper_figures(),
        "command": " ".join("%s=%s" % (k, os.environ[k]) for k in
                            ("SKIP_BIG", "SKIP_MITSUBA", "SETTING", "N_SWEEP", "M_SWEEP", "HEAD_BUILDS", "BIG", "COMPLEX",
                             "COMPLEX_REPEATS", "FRAMES", "REPEATS")
                            if os.environ.get(k)) + (" " if any(os.environ.get(k) for k in (
                                "SKIP_BIG", "SKIP_MITSUBA", "SETTING", "N_SWEEP", "M_SWEEP", "HEAD_BUILDS", "BIG",
                                "COMPLEX", "COMPLEX_REPEATS", "FRAMES", "REPEATS")) else "") +
                   "python3 scripts/performance.py",
    }

    def save():
        res["total_s"] = time.monotonic() - started
        with open(RESULTS, "w") as f:
            json.dump(res, f, indent=1)

    # 1. the headline build and its frames
    # The headline build is the faster of HEAD_BUILDS (default 2), as the
    # frames are the best of their runs: a shared machine's slow spell can
    # add a fifth to one build.
    heads = []
    for i in range(max(1, int(os.environ.get("HEAD_BUILDS", "2")))):
        heads.append(build(vlf, SCENE, N, M, work, "demo_n%d_m%d" % (N, M)))
        log("  build %d: %s s" % (i + 1, heads[-1].get("wall_s")))
    ok_heads = [b for b in heads if b["rc"] == 0]
    head = min(ok_heads, key=lambda b: b["wall_s"]) if ok_heads else heads[-1]
    head["all_wall_s"] = [b.get("wall_s") for b in heads]
    res["head"] = head
    if head["rc"] == 0:
        exr = os.path.join(work, "demo_interpolated.exr")
        res["render_interpolated"] = best_render(vlf, head["field"], "interpolated", work, "demo_interp", frames,
                                                 out_img=exr)
        res["render_nearest"] = best_render(vlf, head["field"], "nearest", work, "demo_nearest", frames)
        res["flip"] = compare(vlf, exr)
        log("  interpolated FLIP %s" % res["flip"])
    save()

    # 2. growth with n and with m
    res["n_sweep"], res["m_sweep"] = [], []
    for n in env_list("N_SWEEP", "100,200,300"):
        b = head if (n, M) == (N, M) else build(vlf, SCENE, n, M, work, "sweep_n%d_m%d" % (n, M))
        res["n_sweep"].append({k: v for k, v in b.items() if k != "stats_lines"})
        if b is not head:
            drop(b)
        save()
    for m in env_list("M_SWEEP", "8,12,16"):
        b = head if (N, m) == (N, M) else build(vlf, SCENE, N, m, work, "sweep_n%d_m%d" % (N, m))
        res["m_sweep"].append({k: v for k, v in b.items() if k != "stats_lines"})
        if b is not head:
            drop(b)
        save()
    drop(head)

    # 3. the Figure 1(c) setting
    bn, bm = env_setting("BIG", "1000x8")
    if os.environ.get("SKIP_BIG"):
        res["big"] = {"n": bn, "m": bm, "skipped": True}
        log("n=%d m=%d skipped (SKIP_BIG=1)" % (bn, bm))
    else:
        b = build(vlf, SCENE, bn, bm, work, "big_n%d_m%d" % (bn, bm), timeout=float(os.environ.get("BIG_TIMEOUT",
                                                                                                    "1800")))
        b["timeout_s"] = float(os.environ.get("BIG_TIMEOUT", "1800"))
        res["big"] = b
        drop(b)
    save()

    # 4. frame time against scene complexity
    cn, cm = env_setting("COMPLEX", "200x12")
    res["complexity"] = {"n": cn, "m": cm, "scenes": {}}
    # Both fields are built first and their frames timed in turn, run by run
    # (COMPLEX_REPEATS rounds, default 9), so that a slow spell of a shared
    # machine falls on both scenes alike; the best run of each counts.
    built = {}
    for name, (path, count) in complexity_scenes(work).items():
        b = build(vlf, path, cn, cm, work, "%s_n%d_m%d" % (name, cn, cm))
        built[name] = b
        res["complexity"]["scenes"][name] = {"spheres": count,
                                             "build": {k: v for k, v in b.items() if k != "stats_lines"}}
    rounds = int(os.environ.get("COMPLEX_REPEATS", "9"))
    res["complexity"]["repeats"] = rounds
    runs = {}
    for i in range(rounds):
        for name, b in built.items():
            if b["rc"] != 0:
                continue
            for key, mode, extra in COMPLEXITY_MODES:
                runs.setdefault((name, key), []).append(
                    render_stats(vlf, b["field"], mode, work, "%s_%s_%d" % (name, key, i), frames, extra=extra))
    for (name, mode), rs in runs.items():
        best = best_of(rs)
        log("  %s render %-12s frame %s ms (runs %s)" % (name, mode, best.get("frame_ms"), best["all_frame_ms"]))
        res["complexity"]["scenes"][name][mode] = best
    # Where the difference goes: a profile of each field's frames on one thread.
    prof = {}
    if shutil.which("perf") and not os.environ.get("SKIP_PROFILE"):
        for name, b in built.items():
            if b["rc"] == 0:
                prof[name] = profile(vlf, b["field"], work, name, int(os.environ.get("PROFILE_FRAMES", "400")))
                log("  %s profile: %s" % (name, prof[name].get("error") or "%d functions" % len(
                    prof[name]["ms_per_frame"])))
    res["complexity"]["profile"] = prof
    # The same frames counted by cachegrind's simulated caches and branch
    # predictor (deterministic, unlike the timings): instructions, branch
    # mispredictions and cache misses per frame.
    sim = {}
    if shutil.which("valgrind") and not os.environ.get("SKIP_CACHEGRIND"):
        for name, b in built.items():
            if b["rc"] == 0:
                sim[name] = simulate(vlf, b["field"], work, name)
                log("  %s cachegrind: %s" % (name, sim[name]))
    res["complexity"]["simulated"] = sim
    for b in built.values():
        drop(b)
    save()

    # 5. Mitsuba's curve on the same view
    target_flip = res.get("flip", {}) and res["flip"]["flip"]
    if os.environ.get("SKIP_MITSUBA"):
        log("Mitsuba curve not rerun (SKIP_MITSUBA=1)")
        res["mitsuba_rerun"] = False
    else:
        cmd = [sys.executable, "scripts/mitsuba_curve.py", "--json", MITSUBA_JSON]
        if target_flip:
            cmd += ["--reach", str(target_flip)]
        env = dict(os.environ, VLF=vlf)
        log("Mitsuba curve: " + " ".join(cmd))
        p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        print(p.stdout, flush=True)
        res["mitsuba_rerun"] = True
        res["mitsuba_stdout"] = p.stdout
    try:
        with open(MITSUBA_JSON) as f:
            res["mitsuba"] = json.load(f)
    except (OSError, ValueError):
        res["mitsuba"] = {"ok": False, "error": "no mitsuba_curve.json"}
    res["mitsuba_readme"] = readme_mitsuba()
    save()
    write_doc(res)
    log("wrote %s (%.0f s)" % (DOC, res["total_s"]))
    if not os.environ.get("SKIP_HEADLINE"):
        import headline
        headline.main()


def f1(v, spec=".1f", unit=""):
    return "n/a" if v is None else format(v, spec) + unit


def mib(kib):
    return None if kib is None else kib / 1024


def verdict(ok):
    return "n/a" if ok is None else ("**met**" if ok else "**missed**")


def write_doc(r):
    N, M = r["setting"]
    pp = r["paper"]
    head = r.get("head", {})
    ri = r.get("render_interpolated", {})
    rn = r.get("render_nearest", {})
    big = r.get("big", {})
    L = []
    L.append("# Performance: vlf against issue 5's targets and the paper\n")
    L.append("Generated by `scripts/performance.py` on %s (engine `%s`, %.0f min run). Regenerate this page and "
             "`docs/images/performance/*.json` from the repository root with:\n" % (r["date"], r["git"],
                                                                                      r.get("total_s", 0) / 60))
    L.append("    python3 scripts/performance.py\n")
    L.append("(`SKIP_BIG=1` skips the n = 1000, m = 8 build; this page was made with `%s`.) The Mitsuba 3 curve "
             "comes from `python3 scripts/mitsuba_curve.py`, which the script runs.\n" % r["command"])
    L.append("What a dense mesh costs (`knot_box` against `paper_a_front`, frame and build measured side by side, "
             "and a 1 000 000-triangle mesh's build) is on its own page, [mesh-cost.md](mesh-cost.md), made by "
             "`python3 scripts/mesh_cost.py`.\n")
    busy = r["loadavg_start"] >= 1.5
    L.append("**All timings are from a %s-core machine%s** (1-minute load average %.1f when the run started%s); "
             "frame times are the best of %d runs of %d frames. Machine:\n" % (
                 r["nproc"], " shared with other work" if busy else "",
                 r["loadavg_start"], ", so they are noisy and pessimistic" if busy else
                 "; nothing else of ours ran beside it, but the machine's other tenants come and go: timings are "
                 "the best of several runs",
                 r.get("repeats", 2), r["frames"]))
    L.append("```\n$ nproc\n%s\n$ lscpu | head\n%s\n$ free -h\n%s\n```\n" % (r["nproc"], r["lscpu"], r["free"]))
    L.append("Scene: `%s` (the built-in demo, the paper's Figure 1(a) box) at n = %d, m = %d, default transport, "
             "built to convergence (the default threshold). GB and MB in the targets are read as 10^9 and 10^6 "
             "bytes; measured sizes are given in MiB/GiB (2^20, 2^30).\n" % (SCENE, N, M))

    # targets
    L.append("## Targets\n")
    L.append("| what | target (issue 5) | measured here | paper (SGI %s) | verdict |" % (pp.get("a_machine") or "Onyx 2"))
    L.append("|---|---|---|---|---|")
    ok_all = []

    def row(what, target, measured, paper, ok):
        ok_all.append((what, ok))
        L.append("| %s | %s | %s | %s | %s |" % (what, target, measured, paper, verdict(ok)))

    bw = head.get("wall_s") if head.get("rc") == 0 else None
    row("build n = %d, m = %d (wall)" % (N, M), "<= 20 s", f1(bw, ".1f", " s") + (
        " (the faster of builds of %s s)" % ", ".join(f1(x, ".1f") for x in head["all_wall_s"])
        if len(head.get("all_wall_s", [])) > 1 else ""),
        f1(pp.get("a_minutes"), ".0f", " min (5 cycles)"), None if bw is None else bw <= 20)
    rss = head.get("rss_kib")
    row("build peak resident memory", "<= 1 GB", f1(rss and rss * 1024 / 2 ** 30, ".2f", " GiB"),
        f1(pp.get("a_gb"), ".0f", " GB"), None if rss is None else rss * 1024 <= 1 * GB)
    fn = rn.get("frame_ms")
    row("300 x 300 frame, nearest", "<= 5 ms", f1(fn, ".2f", " ms"), f1(pp.get("a_image_s"), ".0f", " s per image"),
        None if fn is None else fn <= 5)
    fi = ri.get("frame_ms")
    row("300 x 300 frame, interpolated (default)", "<= 15 ms", f1(fi, ".2f", " ms"),
        f1(pp.get("a_image_s"), ".0f", " s per image"), None if fi is None else fi <= 15)
    fb = head.get("file_bytes")
    row("field file size", "<= 300 MB", f1(fb and fb / 2 ** 20, ".0f", " MiB"), "not given",
        None if fb is None else fb <= 300 * MB)
    # The load, like the frames, is the best of the runs (each `vlf render`
    # of the headline field loads it once, from the page cache).
    loads = [x for x in (ri.get("all_load_s") or [ri.get("load_s")]) + (rn.get("all_load_s") or [rn.get("load_s")])
             if x is not None]
    ld = min(loads) if loads else None
    row("field load time", "<= 1 s", f1(ld, ".2f", " s") + (
        " (best of %d render runs, the file in the page cache; all %.2f-%.2f s)" % (len(loads), min(loads), max(loads))
        if ld else ""), "not given", None if ld is None else ld <= 1)
    if big.get("skipped"):
        row("n = %d, m = %d build" % (big["n"], big["m"]), "<= 5 min", "skipped (SKIP_BIG=1)",
            f1(pp.get("c_hours"), ".2f", " h"), None)
        row("n = %d, m = %d peak memory" % (big["n"], big["m"]), "<= 12 GB", "skipped (SKIP_BIG=1)",
            f1(pp.get("c_gb"), ".1f", " GB"), None)
    elif big:
        bws = big.get("wall_s")
        if big.get("rc") == 0:
            meas, ok = f1(bws / 60, ".1f", " min") + " (%.0f s)" % bws, bws <= 300
        elif big.get("timed_out"):
            meas, ok = "> %.0f min (stopped at the %.0f s limit)" % (big["timeout_s"] / 60, big["timeout_s"]), False
        else:
            meas, ok = "failed after %.0f s: %s" % (bws, big.get("error", "")), False
        row("n = %d, m = %d build" % (big["n"], big["m"]), "<= 5 min", meas, f1(pp.get("c_hours"), ".2f", " h"), ok)
        brss = big.get("rss_kib")
        row("n = %d, m = %d peak memory" % (big["n"], big["m"]), "<= 12 GB",
            f1(brss and brss * 1024 / 2 ** 30, ".2f", " GiB") + ("" if big.get("rc") == 0 else " (when stopped)"),
            f1(pp.get("c_gb"), ".1f", " GB"), None if brss is None else (brss * 1024 <= 12 * GB and big.get("rc") == 0))
    cx = r.get("complexity", {}).get("scenes", {})
    if "spheres_1" in cx and "spheres_1000" in cx:
        for mode, label in (("interpolated", "default (interpolated)"), ("nearest", "nearest")):
            a = cx["spheres_1"].get(mode, {}).get("frame_ms")
            b = cx["spheres_1000"].get(mode, {}).get("frame_ms")
            d = (b - a) / a if a and b else None
            row("frame time, 1 vs 1000 spheres (n = %d, m = %d), %s" % (r["complexity"]["n"], r["complexity"]["m"],
                                                                         label),
                "within 10%", "%.2f vs %.2f ms (%+.1f%%)" % (a, b, 100 * d) if d is not None else "n/a",
                "not given", None if d is None else abs(d) <= 0.10)
    if head.get("rc") == 0:
        L.append("\nThe n = %d, m = %d field: %s rays, %s T-intersections, %s elements, **%s bytes per "
                 "T-intersection** in memory (engine's count), %s in memory, file %s on disk, %s propagation "
                 "cycles." % (N, M, head.get("rays", "n/a"), head.get("t_intersections", "n/a"),
                              head.get("elements", "n/a"), f1(head.get("bytes_per_t")),
                              f1(head.get("field_mem_bytes") and head["field_mem_bytes"] / 2 ** 20, ".0f", " MiB"),
                              f1(fb and fb / 2 ** 20, ".0f", " MiB"), head.get("cycles", "n/a")))
    met = [w for w, ok in ok_all if ok]
    missed = [w for w, ok in ok_all if ok is False]
    L.append("\nMet: %s. Missed: %s.\n" % ("; ".join(met) or "none", "; ".join(missed) or "none"))
    L.append("Paper figures are read from `%s` (section 5): Figure 1(a), n = 300, m = 16, \"just over %s minutes\", "
             "\"about %s Gb\", \"about %s seconds\" per 300 x 300 image; Figure 1(c), n = 1000, m = 8, %s hours, "
             "%s Gb.\n" % (pp["source"], f1(pp.get("a_minutes"), ".0f"), f1(pp.get("a_gb"), ".0f"),
                           f1(pp.get("a_image_s"), ".0f"), f1(pp.get("c_hours"), ".2f"), f1(pp.get("c_gb"), ".1f")))

    # headline ratio
    L.append("## Headline: a new view from the field against a new path-traced view\n")
    flip = (r.get("flip") or {}).get("flip")
    mit = r.get("mitsuba", {})
    readme = r.get("mitsuba_readme", [])
    if mit.get("ok"):
        pts, src = mit["points"], "measured here by `scripts/mitsuba_curve.py` (Mitsuba %s, variant `%s`)" % (
            mit.get("mitsuba_version"), mit.get("variant"))
        if mit.get("variant_failures"):
            src += "; variants that did not run here: " + ", ".join(
                "`%s` (%s)" % (k, v.replace("|", "/")) for k, v in mit["variant_failures"].items())
        if not r.get("mitsuba_rerun"):
            src += " (from an earlier run's `docs/images/performance/mitsuba_curve.json`)"
    else:
        pts, src = readme, ("**fallback**: Mitsuba could not be run here (%s), so this uses the figures in "
                            "`../shared/tools/README.md`" % mit.get("error", "unknown"))
    if mit.get("ok") and mit.get("repeats"):
        src += ", fastest of %d renders per sample count" % mit["repeats"]
    L.append("Mitsuba 3 on `%s`, 300 x 300, render time only (scene loading excluded), FLIP against the 4096-spp "
             "reference; %s:\n" % (SCENE, src))
    L.append("| spp | seconds | FLIP |")
    L.append("|---|---|---|")
    fastest = {}
    for p in pts:  # a sample count measured twice (curve extended) is listed once, its faster run
        if p["spp"] not in fastest or p["seconds"] < fastest[p["spp"]]["seconds"]:
            fastest[p["spp"]] = p
    for p in sorted(fastest.values(), key=lambda p: p["spp"]):
        L.append("| %d | %.2f | %s |" % (p["spp"], p["seconds"], f1(p.get("flip"), ".4f")))
    if mit.get("ok") and readme:
        L.append("\nFor comparison, `../shared/tools/README.md` gives (its own run, same machine type): " +
                 ", ".join("%d spp %.1f s FLIP %.3f" % (p["spp"], p["seconds"], p["flip"]) for p in readme) + ".")
    L.append("")
    if flip is not None and fi is not None and pts:
        t, kind = time_to_reach(pts, flip)
        L.append("vlf at n = %d, m = %d, default (`interpolated`) reconstruction, first view: FLIP **%.4f** "
                 "(RMSE %.5f, relMSE %.5f) in **%.2f ms** per frame.\n" % (
                     N, M, flip, r["flip"]["rmse"], r["flip"]["relmse"], fi))
        if kind == "interpolated":
            L.append("Mitsuba reaches FLIP %.4f in about **%.2f s** (log-log interpolation between the bracketing "
                     "points of its curve), so a new view from the field is **%.0fx** faster than path tracing it "
                     "to the same FLIP." % (flip, t, t / (fi / 1000)))
        elif kind == "at most":
            L.append("Mitsuba is already at or below FLIP %.4f with its fewest samples, in at most **%.2f s**; a new "
                     "view from the field is then at most **%.0fx** faster than path tracing it to the same FLIP." % (
                         flip, t, t / (fi / 1000)))
        else:
            L.append("Mitsuba does not reach FLIP %.4f within its curve (best %.4f at %.2f s), so it needs **more "
                     "than %.2f s**: a new view from the field is **more than %.0fx** faster than path tracing it "
                     "to the same FLIP." % (flip, min(p["flip"] for p in pts if p.get("flip") is not None), t, t,
                                             t / (fi / 1000)))
        if bw is not None:
            per_view = t - fi / 1000
            views = bw / per_view if per_view > 0 else None
            n_views = views and math.ceil(views)
            L[-1] += (" The build (%.1f s wall) pays for itself after **%s** %s (build time / (Mitsuba time per "
                     "view - vlf frame time) = %.1f / (%.2f - %.4f))%s.\n" % (
                         bw, f1(n_views, ".0f"), "view" if n_views == 1 else "views", bw, t, fi / 1000,
                         "; fewer, since Mitsuba needs more than that" if kind == "more than" else
                         ("; at least that many" if kind == "at most" else "")))
    else:
        L.append("Headline not computed (a build, render or the Mitsuba curve failed).\n")

    # growth
    def sweep_table(rows, title):
        L.append("### %s\n" % title)
        L.append("| n | m | rays | T-intersections | build wall s | rasterise + link s | propagate s | cycles | "
                 "peak RSS MiB | field in memory MiB | file MiB | bytes/T |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for b in rows:
            if b.get("rc") != 0:
                L.append("| %d | %d | failed: %s |||||||||" % (b["n"], b["m"], b.get("error", "")))
                continue
            L.append("| %d | %d | %s | %s | %.1f | %s | %s | %s | %s | %s | %s | %s |" % (
                b["n"], b["m"], b.get("rays", "n/a"), b.get("t_intersections", "n/a"), b["wall_s"],
                f1(b.get("rasterise_s"), ".2f"), f1(b.get("propagate_s"), ".2f"), b.get("cycles", "n/a"),
                f1(mib(b.get("rss_kib")), ".0f"), f1(b.get("field_mem_bytes") and b["field_mem_bytes"] / 2 ** 20, ".0f"),
                f1(b.get("file_bytes") and b["file_bytes"] / 2 ** 20, ".0f"), f1(b.get("bytes_per_t"), ".1f")))
        ok = [b for b in rows if b.get("rc") == 0]
        if len(ok) >= 2:
            a, z = ok[0], ok[-1]
            key = "n" if a["n"] != z["n"] else "m"
            x = math.log(z[key] / a[key])
            et = math.log(z["wall_s"] / a["wall_s"]) / x if a["wall_s"] > 0 else float("nan")
            em = math.log(z["rss_kib"] / a["rss_kib"]) / x if a.get("rss_kib") and z.get("rss_kib") else float("nan")
            eT = (math.log(z["t_intersections"] / a["t_intersections"]) / x
                  if a.get("t_intersections") and z.get("t_intersections") else float("nan"))
            L.append("\nFrom %s = %d to %d: build time grows as %s^%.2f, peak memory as %s^%.2f, T-intersections "
                     "as %s^%.2f (exponents fitted between the end points).\n" % (
                         key, a[key], z[key], key, et, key, em, key, eT))
        else:
            L.append("")

    L.append("## How build time and memory grow with n and m\n")
    sweep_table(r.get("n_sweep", []), "n at m = %d" % M)
    sweep_table(r.get("m_sweep", []), "m at n = %d" % N)

    L.append("## The paper's Figure 1(c) setting\n")
    if big.get("skipped"):
        L.append("n = %d, m = %d was skipped (`SKIP_BIG=1`).\n" % (big["n"], big["m"]))
    elif big:
        L.append("n = %d, m = %d on the demo scene (the paper's Figure 1(c) had all walls specular): %s, peak "
                 "resident memory %s; paper: %s h and %s GB.\n" % (
                     big["n"], big["m"],
                     ("built in %.1f s (%.1f min)" % (big["wall_s"], big["wall_s"] / 60)) if big.get("rc") == 0 else
                     big.get("error", "failed"), f1(big.get("rss_kib") and big["rss_kib"] * 1024 / 2 ** 30, ".2f",
                                                    " GiB"),
                     f1(pp.get("c_hours"), ".2f"), f1(pp.get("c_gb"), ".1f")))
        if big.get("rc") == 0:
            L.append("Rays %s, T-intersections %s, %s bytes per T-intersection, file %s MiB; rasterise + link %s s, "
                     "propagate %s s over %s cycles.\n" % (
                         big.get("rays", "n/a"), big.get("t_intersections", "n/a"), f1(big.get("bytes_per_t")),
                         f1(big.get("file_bytes") and big["file_bytes"] / 2 ** 20, ".0f"),
                         f1(big.get("rasterise_s"), ".1f"), f1(big.get("propagate_s"), ".1f"), big.get("cycles", "n/a")))

    L.append("## Frame time against scene complexity\n")
    c = r.get("complexity", {})
    if cx:
        L.append("Two scenes written by the script: the demo box and its light with 1 small sphere (radius 0.035), "
                 "and with 1000 such spheres on a 10 x 10 x 10 grid (x, z in [-0.8, 0.8], y in [-0.8, 0.3]); both "
                 "built at n = %d, m = %d and rendered at 300 x 300.\n" % (c["n"], c["m"]))
        L.append("| scene | spheres | T-intersections | build wall s | interpolated ms | nearest ms | every pixel "
                 "marched ms | marches per frame | primitives met per pixel between anchors | cells / samples / "
                 "exact tests per march |")
        L.append("|---|---|---|---|---|---|---|---|---|---|")
        for name, e in cx.items():
            b = e["build"]
            mc = e.get("interpolated", {}).get("marches") or {}
            L.append("| %s | %d | %s | %s | %s | %s | %s | %s | %s | %s |" % (
                name, e["spheres"], b.get("t_intersections", "n/a"), f1(b.get("wall_s")),
                f1(e.get("interpolated", {}).get("frame_ms"), ".2f"), f1(e.get("nearest", {}).get("frame_ms"), ".2f"),
                f1(e.get("marched", {}).get("frame_ms"), ".2f"), mc.get("per_frame", "n/a"),
                f1(mc.get("among"), ".2f"),
                "%.1f / %.1f / %.1f" % (mc["cells"], mc["samples"], mc["tests"]) if mc else "n/a"))
        ratios = []
        for key, label in (("interpolated", "interpolated (default)"), ("nearest", "nearest"),
                           ("marched", "interpolated with every pixel marched")):
            a = cx.get("spheres_1", {}).get(key, {}).get("frame_ms")
            b = cx.get("spheres_1000", {}).get(key, {}).get("frame_ms")
            if a and b:
                ratios.append("%s %+.1f%%" % (label, 100 * (b - a) / a))
        if ratios:
            L.append("\n1000 spheres against 1: " + "; ".join(ratios) + ".")
        sim = c.get("simulated") or {}
        q1, q2 = sim.get("spheres_1", {}), sim.get("spheres_1000", {})
        if "Ir" in q1 and "Ir" in q2:
            L.append("\nThe interpolated frame counted by `valgrind --tool=cachegrind --branch-sim=yes --cache-sim=yes` "
                     "(one thread, 48 KiB L1, 2 MiB last-level cache; per frame, a run of 10 frames less a run of "
                     "none; deterministic where timings are not):\n")
            L.append("| per frame | 1 sphere | 1000 spheres | ratio |")
            L.append("|---|---|---|---|")
            for k, label in (("Ir", "instructions"), ("Bcm", "mispredicted conditional branches"),
                             ("D1mr", "L1 data read misses"), ("DLmr", "last-level read misses")):
                L.append("| %s | %.0f | %.0f | %.2f |" % (label, q1[k], q2[k], q2[k] / q1[k] if q1[k] else 0))
        prof = c.get("profile") or {}
        p1, p2 = prof.get("spheres_1", {}), prof.get("spheres_1000", {})
        if "ms_per_frame" in p1 and "ms_per_frame" in p2:
            def clean(symbols):
                out = {}
                for k, v in symbols.items():
                    k = re.split(r"\s{2,}", k)[0]
                    out[k] = out.get(k, 0.0) + v
                return out
            s1, s2 = clean(p1["ms_per_frame"]), clean(p2["ms_per_frame"])
            names = sorted(set(s1) | set(s2), key=lambda k: -abs(s2.get(k, 0) - s1.get(k, 0)))[:12]
            L.append("\nWhere the time goes: `perf record -e cpu-clock` over one thread rendering %d frames of each "
                     "field (%.2f vs %.2f ms a frame on one thread), self time per function in ms per frame, the "
                     "functions whose time differs most between the two first (the load's, e.g. decoding, are "
                     "spread over the frames):\n" % (p1["frames"], p1["frame_ms"], p2["frame_ms"]))
            L.append("| function | 1 sphere ms | 1000 spheres ms | difference |")
            L.append("|---|---|---|---|")
            for k in names:
                L.append("| `%s` | %.2f | %.2f | %+.2f |" % (k, s1.get(k, 0), s2.get(k, 0), s2.get(k, 0) - s1.get(k, 0)))
        L.append("\nFrame times are the best of %s runs of each scene, the two scenes' runs taken in turn (so "
                 "that a slow spell of the machine falls on both alike). March counts are from the interpolated "
                 "run's `vlf render --stats`.\n" % c.get("repeats", "REPEATS"))

    # where the time and memory go
    L.append("## Where the time and memory go\n")
    if head.get("rc") == 0:
        L.append("The engine's own `--stats` for the n = %d, m = %d build:\n" % (N, M))
        L.append("```\n" + "\n".join(head.get("stats_lines", [])) + "\n```\n")
        L.append("The layout behind the memory figures (16-bit depths, palette primitive ids, sparse element "
                 "links, grouped ray starts, half-float radiance, buffers reused across cycles) is described in "
                 "[design.md](design.md#memory-layout-issue-5).\n")
        cyc = head.get("cycle_s", [])
        if cyc:
            L.append("Per-cycle propagation time (s): " + ", ".join("%.2f" % x for x in cyc) + ".\n")
        tot = head["wall_s"]
        ras, prop, sav = head.get("rasterise_s"), head.get("propagate_s"), head.get("saved_s")
        if ras is not None and prop is not None:
            other = max(0.0, tot - ras - prop - (sav or 0))
            L.append("Of the %.1f s wall: rasterise + link %.1f s (%.0f%%), propagate %.1f s (%.0f%%), save %s s, "
                     "the rest (scene loading, start-up, exit) %.1f s.\n" % (
                         tot, ras, 100 * ras / tot, prop, 100 * prop / tot, f1(sav, ".1f"), other))
        if bw is not None and bw > 20:
            L.append("- Build: %.1f s is %.0f%% over 20 s; propagation takes %s s of it, rasterise + link %s s "
                     "(builds: %s s)." % (bw, 100 * (bw - 20) / 20, f1(prop, ".1f"), f1(ras, ".1f"),
                                          ", ".join(f1(x, ".1f") for x in head.get("all_wall_s", [bw]))))
        if rss is not None and rss * 1024 > GB:
            fm = head.get("field_mem_bytes")
            L.append("- Memory: peak %.2f GiB is %.1fx the 1 GB budget; the field itself is %s in memory (%s bytes "
                     "per T-intersection over %s T-intersections); the other %s of the peak is the build's "
                     "working state beyond the field. Fitting 1 GB needs the field at most %.1f bytes per "
                     "T-intersection with no working state on top." % (
                         rss * 1024 / 2 ** 30, rss * 1024 / GB, f1(fm and fm / 2 ** 30, ".2f", " GiB"),
                         f1(head.get("bytes_per_t")), head.get("t_intersections", "n/a"),
                         f1(fm and (rss * 1024 - fm) / 2 ** 30, ".2f", " GiB"),
                         GB / head["t_intersections"] if head.get("t_intersections") else float("nan")))
        if fb is not None and fb > 300 * MB and head.get("t_intersections"):
            L.append("- File: %.0f MiB over %d T-intersections is %.1f bytes each on disk; 300 MB allows %.1f, "
                     "i.e. %.1fx smaller (the compact layout of issue 5, point 1: quantised depths, "
                     "shared-exponent radiance, nothing on disk that only propagation needs)." % (fb / 2 ** 20, head["t_intersections"], fb / head["t_intersections"],
                                             300 * MB / head["t_intersections"], fb / (300 * MB)))
        if ld is not None and ld > 1:
            L.append("- Load: %.2f s for %.0f MiB is %.0f MiB/s; a 1 s load of this file needs %.1fx the "
                     "throughput or a smaller file." % (ld, (fb or 0) / 2 ** 20, (fb or 0) / 2 ** 20 / ld, ld))
        if fn is not None and fn > 5:
            L.append("- Nearest frame: %.2f ms, %.1fx over 5 ms." % (fn, fn / 5))
        if fi is not None and fi > 15:
            mc = ri.get("marches") or {}
            L.append("- Interpolated frame: %.2f ms, %.1fx over 15 ms. The frame marches %s rays through the field "
                     "(anchor pixels, pixels between them whose anchors met too much, mirror bounces), each "
                     "crossing %s cells and reading %s samples; %s of %s pixels are met exactly among their "
                     "anchors' primitives instead (`vlf render --stats`). Profile it with `perf record -g` over "
                     "`vlf render FIELD --stats --frames 300`: the march and the irradiance look-up lead." % (
                         fi, fi / 15, mc.get("per_frame", "n/a"), mc.get("cells", "n/a"), mc.get("samples", "n/a"),
                         mc.get("met_pixels", "n/a"), mc.get("pixels", "n/a")))
        if "spheres_1" in cx and "spheres_1000" in cx:
            t1 = cx["spheres_1"]["build"].get("t_intersections")
            t2 = cx["spheres_1000"]["build"].get("t_intersections")
            a = cx["spheres_1"].get("interpolated", {}).get("frame_ms")
            b = cx["spheres_1000"].get("interpolated", {}).get("frame_ms")
            m1 = cx["spheres_1"].get("interpolated", {}).get("marches") or {}
            m2 = cx["spheres_1000"].get("interpolated", {}).get("marches") or {}
            if t1 and t2 and a and b and abs(b - a) / a > 0.10:
                na = cx["spheres_1"].get("nearest", {}).get("frame_ms")
                nb = cx["spheres_1000"].get("nearest", {}).get("frame_ms")
                ma = cx["spheres_1"].get("marched", {}).get("frame_ms")
                mb = cx["spheres_1000"].get("marched", {}).get("frame_ms")
                near = ""
                if na and nb:
                    near = (" The nearest look-up reads one ray per pixel (its first depth when the eye lies before "
                            "the ray's surfaces, as here) and took %.2fx as long on the denser field (%s)." % (
                                nb / na, "within the target" if abs(nb - na) / na <= 0.10 else "outside the target"))
                per = ""
                if m1 and m2:
                    per = (" `vlf render --stats`: %d vs %d marches per frame (the anchors are a fixed quarter of "
                           "the pixels); pixels between anchors met %s vs %s primitives each (one where their "
                           "anchors agree on a surface, more where a silhouette passes between them); per march "
                           "%.1f vs %.1f cells, %.1f vs %.1f samples read and %.1f vs %.1f primitives met exactly." % (
                               m1["per_frame"], m2["per_frame"], f1(m1.get("among"), ".2f"), f1(m2.get("among"), ".2f"),
                               m1["cells"], m2["cells"], m1["samples"], m2["samples"], m1["tests"], m2["tests"]))
                marched = ""
                if ma and mb:
                    marched = (" With every pixel marched (no anchors' shortcut; %.2f vs %.2f ms) the dense field is "
                               "still %+.0f%% slower: the march itself does more where surfaces crowd near the "
                               "ray." % (ma, mb, 100 * (mb - ma) / ma))
                sim = c.get("simulated") or {}
                q1, q2 = sim.get("spheres_1", {}), sim.get("spheres_1000", {})
                branches = ""
                if "Ir" in q1 and "Ir" in q2 and q1["Ir"] and q1["Bcm"]:
                    branches = (" Cachegrind's counts (table above): %.2fx the instructions but %.2fx the "
                                "mispredicted branches. Over walls every pixel takes the same path (the same "
                                "primitive, the same map, a march that skips to one plane), so the branches that "
                                "choose it are predicted; among spheres they change from pixel to pixel." % (
                                    q2["Ir"] / q1["Ir"], q2["Bcm"] / q1["Bcm"]))
                L.append("- Complexity: the 1000-sphere field has %.2fx the T-intersections of the 1-sphere field "
                         "and its interpolated frame takes %.2fx as long.%s%s The default frame's extra cost "
                         "follows the silhouettes and the depth of surfaces near each ray, not the count of "
                         "objects.%s%s The profile above shows where it goes: the march, the pass over the pixels "
                         "between anchors (more primitives met there) and the spheres' meetings and map look-ups. "
                         "Tried without shortening the frame enough to matter: a narrower steep-sample band, windows "
                         "of the depth lists counted without branching (samples read per march 11.1 -> 4.1 on the "
                         "1000-sphere field, 11.1 in this page as it was generated at engine 9b23d0d; the frame not "
                         "measurably shorter on this machine), a stepping of the march without "
                         "branches, a row's surfaces found before its shading in a second loop (the same "
                         "mispredictions, more instructions), forming the frame in 16 x 16 pixel tiles, sphere maps "
                         "aligned to cache lines, "
                         "and leaving out of the anchors' records the spheres their rays pass far from (almost none "
                         "of the records' spheres are: they are the silhouettes' own). What could close it: work "
                         "per pixel that does not depend on what the pixel sees, e.g. the pixels between anchors "
                         "sorted by the path they take (anchors agreeing or not; wall or sphere) before they are met "
                         "and shaded, so that each group's branches are predicted, and a march that reads one "
                         "record per cell (the nearest front surface beyond a depth) instead of every sample near "
                         "the ray. For views of many small objects the nearest look-up is the constant-time "
                         "frame." % (t2 / t1, b / a, per, marched, branches, near))
        L.append("\nRender `--stats` (best run):\n")
        L.append("```\n" + "\n".join(["interpolated:"] + ri.get("stats_lines", []) + ["nearest:"] +
                                       rn.get("stats_lines", [])) + "\n```")
    else:
        L.append("The n = %d, m = %d build failed: %s\n" % (N, M, head.get("error", "")))
    try:  # the headline section (scripts/headline.py) from its own JSON, kept across rewrites
        import headline
        with open(headline.JSON) as f:
            L.append("\n" + headline.section(json.load(f)))
    except (OSError, ValueError):
        pass
    with open(DOC, "w") as f:
        f.write("\n".join(L).rstrip() + "\n")


if __name__ == "__main__":
    main()
