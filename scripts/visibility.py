#!/usr/bin/env python3
"""The eye's two ways of finding what a ray meets, side by side in one run:
`--visibility exact` (the default: every ray cast through a hierarchy over
the field's primitives) against `--visibility field` (marched through the
subfields, the anchors' reconstruction between), on the same fields and the
same binary: frame time (the rounds alternated, the best kept), FLIP against
the Mitsuba references, the dark outliers, and the frame-time ratios of issue
13 point 6 (knot_box against paper_a_front) and issue 18 point 3 (1000
spheres against 1).

    python3 scripts/visibility.py     # writes docs/visibility.md and docs/images/performance/visibility.json

Environment (all optional): N=300 M=16 (the public scenes' fields),
ROUNDS=3, FRAMES=20, THREADS (vlf --threads; default all cores),
SCENES=paper_a_front,knot_box,... (default all six), SKIP_SPHERES=1,
WORK=/tmp/vlf-visibility (fields are reused from there when present),
VLF / NO_CARGO as in performance.py.
"""

import datetime
import json
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from performance import build, complexity_scenes, log, render_stats, sh, vlf_binary  # noqa: E402

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SHARED = "../shared"
DOC = "docs/visibility.md"
RESULTS = "docs/images/performance/visibility.json"
PUBLIC = ["paper_a_front", "paper_a_inside", "meshes_lens", "knot_box", "closed_room", "near_lens"]
MODES = ["exact", "field"]


def field_for(vlf, scene, n, m, work, tag):
    path = os.path.join(work, tag + ".vlf")
    if os.path.exists(path):
        log("reusing %s" % path)
        return {"field": path, "reused": True}
    return build(vlf, scene, n, m, work, tag)


def flip_of(vlf, scene, image):
    out = sh("%s compare %s/refs/%s.exr %s" % (vlf, SHARED, scene, image))
    m = re.search(r"flip=([\d.]+)", out)
    return float(m.group(1)) if m else None


def dark_outliers(scene, png):
    out = sh("%s scripts/dark_outliers.py --reference %s/refs/%s.png %s" % (sys.executable, SHARED, scene, png))
    m = re.search(r"(\d+) dark outlier", out)
    return int(m.group(1)) if m else None


def main():
    os.chdir(REPO)
    n, m = int(os.environ.get("N", 300)), int(os.environ.get("M", 16))
    rounds, frames = int(os.environ.get("ROUNDS", 3)), int(os.environ.get("FRAMES", 20))
    threads = os.environ.get("THREADS")
    extra = ["--threads", threads] if threads else []
    scenes = os.environ.get("SCENES", ",".join(PUBLIC)).split(",")
    work = os.environ.get("WORK", "/tmp/vlf-visibility")
    os.makedirs(work, exist_ok=True)
    vlf = vlf_binary(work)
    engine = sh("git rev-parse --short HEAD") + ("-dirty" if sh("git status --porcelain -- src") else "")
    started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")
    load = os.getloadavg()[0]
    cpu = sh("lscpu | sed -n 's/^Model name: *//p'") or "unknown CPU"
    fields = {}
    for s in scenes:
        fields[s] = field_for(vlf, "%s/scenes/%s.xml" % (SHARED, s), n, m, work, "%s_n%d_m%d" % (s, n, m))
    if not os.environ.get("SKIP_SPHERES"):
        for name, (path, _) in complexity_scenes(work).items():
            fields[name] = field_for(vlf, path, 200, 12, work, name + "_n200_m12")
    results = {k: {"path": v["field"], "build": v} for k, v in fields.items()}
    for r in range(rounds):
        for k in fields:
            for mode in MODES:
                tag = "%s_%s" % (k, mode)
                d = render_stats(vlf, fields[k]["field"], "interpolated", work, tag, frames,
                                 out_img=os.path.join(work, tag + ".exr"),
                                 extra=["--visibility", mode] + extra)
                best = results[k].setdefault(mode, {"frames_ms": []})
                best["frames_ms"].append(d.get("frame_ms"))
                log("round %d %s %s: %s ms" % (r + 1, k, mode, d.get("frame_ms")))
    for k in fields:
        for mode in MODES:
            res = results[k][mode]
            res["frame_ms"] = min(x for x in res["frames_ms"] if x is not None)
            if k in PUBLIC:
                exr = os.path.join(work, "%s_%s.exr" % (k, mode))
                png = os.path.join(work, "%s_%s.png" % (k, mode))
                sh("%s render %s -o %s --view 0 --visibility %s" % (vlf, fields[k]["field"], png, mode))
                res["flip"] = flip_of(vlf, k, exr)
                res["dark_outliers"] = dark_outliers(k, png)
    json.dump({"engine": engine, "started": started, "n": n, "m": m, "rounds": rounds, "frames": frames,
               "threads": threads, "load": load, "cpu": cpu, "results": results},
              open(RESULTS, "w"), indent=1, default=str)
    write_doc(results, engine, started, n, m, rounds, frames, threads, load, cpu)
    log("wrote %s and %s" % (DOC, RESULTS))


def ratio(results, a, b, mode):
    try:
        return results[b][mode]["frame_ms"] / results[a][mode]["frame_ms"]
    except (KeyError, ZeroDivisionError, TypeError):
        return None


def write_doc(results, engine, started, n, m, rounds, frames, threads, load, cpu):
    fmt = lambda x, f="%.2f": "-" if x is None else f % x
    lines = ["# Exact visibility against visibility from the field", "",
             "Generated by `python3 scripts/visibility.py` on %s UTC (engine `%s`), on this machine (%s, %s; "
             "1-minute load average %.1f at the start). The public scenes' fields are built at n = %d, m = %d, the "
             "sphere pair's at n = 200, m = 12 (the pair of [performance.md](performance.md#frame-time-against-"
             "scene-complexity)); each field is rendered 300 x 300 with `vlf render FIELD --view 0 --stats --frames "
             "%d --visibility MODE`%s, the two modes alternated over %d rounds and the fastest round kept, so "
             "the ratios compare runs made side by side. FLIP is `vlf compare` against `../shared/refs`; dark "
             "outliers are `scripts/dark_outliers.py --reference` (pixels under half the reference's 3 x 3 "
             "median). Raw numbers: `%s`." % (
                 started, engine, cpu, "%s threads" % threads if threads else "all cores", load, n, m, frames,
                 " --threads %s" % threads if threads else "", rounds, RESULTS), "",
             "`exact` (the default) casts every ray the eye follows (pixel centres, edge rays, mirror and glass "
             "bounces, glossy samples and their shadow tests) through a bounding volume hierarchy over the field's "
             "primitives; the light at what it meets is read from the field as before. `field` marches them through "
             "the subfields as the paper's eye looks rays up (the anchors' reconstruction between).", "",
             "| scene | exact ms | field ms | field / exact | exact FLIP | field FLIP | exact dark outliers | "
             "field dark outliers |", "|---|---|---|---|---|---|---|---|"]
    for k, r in results.items():
        e, f = r.get("exact", {}), r.get("field", {})
        sp = (f.get("frame_ms") / e["frame_ms"]) if e.get("frame_ms") and f.get("frame_ms") else None
        lines.append("| `%s` | %s | %s | %s | %s | %s | %s | %s |" % (
            k, fmt(e.get("frame_ms")), fmt(f.get("frame_ms")), fmt(sp, "%.2fx"), fmt(e.get("flip"), "%.4f"),
            fmt(f.get("flip"), "%.4f"), fmt(e.get("dark_outliers"), "%d"), fmt(f.get("dark_outliers"), "%d")))
    lines += ["", "Frame-time ratios within one run (the targets of issue 13 point 6 and issue 18 point 3):", "",
              "| pair | exact | field | target |", "|---|---|---|---|"]
    for a, b, target in (("paper_a_front", "knot_box", "<= 1.25x"), ("spheres_1", "spheres_1000", "<= 1.10x")):
        lines.append("| `%s` / `%s` | %s | %s | %s |" % (b, a, fmt(ratio(results, a, b, "exact"), "%.2fx"),
                                                         fmt(ratio(results, a, b, "field"), "%.2fx"), target))
    lines += ["", "Every round's frames (ms):", ""]
    for k, r in results.items():
        lines.append("- `%s`: exact %s, field %s" % (k, r.get("exact", {}).get("frames_ms"),
                                                   r.get("field", {}).get("frames_ms")))
    open(DOC, "w").write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
