#!/usr/bin/env python3
"""What a dense mesh costs (issue 13, point 6): `knot_box` (a 200 000-triangle
knot in the paper's box) against `paper_a_front` (the same box with spheres),
built and rendered in one run on this machine, so the ratios hold whatever
the machine's speed that day; and a mesh of about 1 000 000 triangles (a
generated torus knot in the same box), built to show it fits in memory.

    python3 scripts/mesh_cost.py            # writes docs/mesh-cost.md and docs/images/performance/mesh_cost.json

Environment (all optional): ROUNDS=3 (render rounds, each scene in turn,
best kept), BUILDS=2 (builds of each, the faster kept), FRAMES=20,
SKIP_MILLION=1, WORK=/tmp/vlf-mesh-cost, VLF / NO_CARGO as in performance.py.
"""

import datetime
import json
import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from performance import build, log, render_stats, sh, vlf_binary  # noqa: E402

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SHARED = "../shared"
DOC = "docs/mesh-cost.md"
RESULTS = "docs/images/performance/mesh_cost.json"
PAIR = ("paper_a_front", "knot_box")


def million_scene(work):
    """The knot_box scene with its knot replaced by a (2, 3) torus knot tube of about 1 000 000 triangles."""
    p, q, rings, segments, tube = 2, 3, 5000, 100, 0.07
    obj = os.path.join(work, "knot_1m.obj")
    if not os.path.exists(obj):
        with open(obj, "w") as f:
            def centre(u):
                r = 0.32 + 0.12 * math.cos(q * u)
                return (r * math.cos(p * u), r * math.sin(p * u), 0.12 * math.sin(q * u))
            for i in range(rings):
                u = 2 * math.pi * i / rings
                c, c2 = centre(u), centre(u + 1e-3)
                t = [c2[k] - c[k] for k in range(3)]
                tl = math.sqrt(sum(x * x for x in t))
                t = [x / tl for x in t]
                a = [0.0, 0.0, 1.0]
                n = [a[1] * t[2] - a[2] * t[1], a[2] * t[0] - a[0] * t[2], a[0] * t[1] - a[1] * t[0]]
                nl = math.sqrt(sum(x * x for x in n)) or 1.0
                n = [x / nl for x in n]
                b = [t[1] * n[2] - t[2] * n[1], t[2] * n[0] - t[0] * n[2], t[0] * n[1] - t[1] * n[0]]
                for j in range(segments):
                    v = 2 * math.pi * j / segments
                    f.write("v %.6f %.6f %.6f\n" % tuple(c[k] + tube * (math.cos(v) * n[k] + math.sin(v) * b[k])
                                                         for k in range(3)))
            for i in range(rings):
                for j in range(segments):
                    a = i * segments + j + 1
                    b = ((i + 1) % rings) * segments + j + 1
                    c = ((i + 1) % rings) * segments + (j + 1) % segments + 1
                    d = i * segments + (j + 1) % segments + 1
                    f.write("f %d %d %d\nf %d %d %d\n" % (a, b, c, a, c, d))
    xml = os.path.join(work, "knot_1m_box.xml")
    with open(os.path.join(SHARED, "scenes", "knot_box.xml")) as f:
        text = f.read()
    text = text.replace('value="knot.obj"', 'value="%s"' % obj)
    with open(xml, "w") as f:
        f.write(text)
    return xml, 2 * rings * segments


def main():
    os.chdir(REPO)
    work = os.environ.get("WORK", "/tmp/vlf-mesh-cost")
    os.makedirs(work, exist_ok=True)
    vlf = vlf_binary(work)
    rounds = int(os.environ.get("ROUNDS", "3"))
    builds = int(os.environ.get("BUILDS", "2"))
    frames = int(os.environ.get("FRAMES", "20"))
    r = {"date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
         "git": sh("git describe --always --dirty"), "nproc": os.cpu_count(),
         "cpu": sh("grep -m1 'model name' /proc/cpuinfo | cut -d: -f2").strip(),
         "loadavg_start": os.getloadavg()[0], "rounds": rounds, "builds": builds, "frames": frames,
         "scenes": {}}
    fields = {}
    # Builds in turn, each scene's faster kept.
    for i in range(builds):
        for scene in PAIR:
            b = build(vlf, os.path.join(SHARED, "scenes", scene + ".xml"), 300, 16, work, "%s_%d" % (scene, i))
            best = r["scenes"].setdefault(scene, {}).get("build")
            r["scenes"][scene].setdefault("all_build_s", []).append(b.get("wall_s"))
            if b["rc"] == 0 and (best is None or b["wall_s"] < best["wall_s"]):
                r["scenes"][scene]["build"] = {k: v for k, v in b.items() if k != "stats_lines"}
                fields[scene] = b["field"]
    # Frames in turn, round by round, each scene's best kept.
    # The default eye (exact visibility), and the same frame with visibility
    # from the field's march (every pixel marched: the march's own cost).
    for mode, extra in (("default", ()), ("field", ("--visibility", "field")),
                        ("march_every_pixel", ("--visibility", "field", "--march-every-pixel"))):
        for i in range(rounds):
            for scene in PAIR:
                d = render_stats(vlf, fields[scene], "interpolated", work, "%s_%s_%d" % (scene, mode, i), frames,
                                 extra=extra)
                s = r["scenes"][scene]
                s.setdefault("all_frame_ms_" + mode, []).append(d.get("frame_ms"))
                if "frame_ms" in d and ("frame_" + mode not in s or d["frame_ms"] < s["frame_" + mode]["frame_ms"]):
                    s["frame_" + mode] = {k: v for k, v in d.items() if k != "stats_lines"}
    a, b = (r["scenes"][s] for s in PAIR)
    r["frame_ratio"] = b["frame_default"]["frame_ms"] / a["frame_default"]["frame_ms"]
    r["frame_ratio_march"] = b["frame_march_every_pixel"]["frame_ms"] / a["frame_march_every_pixel"]["frame_ms"]
    r["frame_ratio_field"] = b["frame_field"]["frame_ms"] / a["frame_field"]["frame_ms"]
    r["build_ratio"] = b["build"]["wall_s"] / a["build"]["wall_s"]
    log("knot_box / paper_a_front: frame %.2fx (every pixel marched %.2fx), build %.2fx"
        % (r["frame_ratio"], r["frame_ratio_march"], r["build_ratio"]))
    if not os.environ.get("SKIP_MILLION"):
        xml, triangles = million_scene(work)
        m = build(vlf, xml, 300, 16, work, "knot_1m")
        r["million"] = {k: v for k, v in m.items() if k != "stats_lines"}
        r["million"]["triangles"] = triangles
        if m["rc"] == 0:
            d = render_stats(vlf, m["field"], "interpolated", work, "knot_1m_render", frames)
            r["million"]["frame_ms"] = d.get("frame_ms")
            os.remove(m["field"])
    for f in fields.values():
        try:
            os.remove(f)
        except OSError:
            pass
    os.makedirs(os.path.dirname(RESULTS), exist_ok=True)
    with open(RESULTS, "w") as f:
        json.dump(r, f, indent=1)
    write_doc(r)
    log("wrote %s" % DOC)


def write_doc(r):
    a, b = (r["scenes"][s] for s in PAIR)
    L = ["# What a dense mesh costs\n",
         "Generated by `python3 scripts/mesh_cost.py` on %s (engine `%s`), on this %s-core machine (%s; "
         "1-minute load average %.1f at the start). Both scenes are built %d times in turn (the faster kept) and "
         "rendered in %d rounds in turn, %d frames each (the best round kept), so the ratios compare runs made "
         "side by side. The raw numbers are in `%s`.\n"
         % (r["date"], r["git"], r["nproc"], r["cpu"], r["loadavg_start"], r["builds"], r["rounds"], r["frames"],
            RESULTS),
         "`knot_box` is the paper's box with a knot of 200 000 triangles (about a fifth by four fifths of a "
         "cell each at n = 300) in place of the paper's diffuse sphere; `paper_a_front` is the paper's scene. "
         "Both at n = 300, m = 16, defaults, 300 x 300. The default frame casts every ray through a hierarchy over "
         "the field's primitives (exact visibility, [visibility.md](visibility.md)); `--visibility field` marches "
         "them through the field as before.\n",
         "| | paper_a_front | knot_box | ratio | target |",
         "|---|---|---|---|---|",
         "| build (s) | %.1f | %.1f | %.2fx | <= 1.5x |" % (a["build"]["wall_s"], b["build"]["wall_s"],
                                                           r["build_ratio"]),
         "| build peak (MiB) | %.0f | %.0f | | |" % (a["build"]["rss_kib"] / 1024, b["build"]["rss_kib"] / 1024),
         "| T-intersections | %s | %s | | |" % (a["build"].get("t_intersections"), b["build"].get("t_intersections")),
         "| frame, default (ms) | %.2f | %.2f | %.2fx | <= 1.25x |" % (
             a["frame_default"]["frame_ms"], b["frame_default"]["frame_ms"], r["frame_ratio"]),
         "| frame, `--visibility field` (ms) | %.2f | %.2f | %.2fx | |" % (
             a["frame_field"]["frame_ms"], b["frame_field"]["frame_ms"], r["frame_ratio_field"]),
         "| frame, `--visibility field --march-every-pixel` (ms) | %.2f | %.2f | %.2fx | |" % (
             a["frame_march_every_pixel"]["frame_ms"], b["frame_march_every_pixel"]["frame_ms"],
             r["frame_ratio_march"]),
         "",
         "Every build's seconds: paper_a_front %s, knot_box %s. Every round's default frame (ms): paper_a_front "
         "%s, knot_box %s.\n" % (a["all_build_s"], b["all_build_s"], a["all_frame_ms_default"],
                                 b["all_frame_ms_default"])]
    m = r.get("million")
    if m:
        if m["rc"] == 0:
            L.append("A mesh of %d triangles (a torus knot tube generated by the script, in the same box), n = 300, "
                     "m = 16: built in %.1f s, peak resident memory %.0f MiB, %s T-intersections; its default "
                     "frame %s ms.\n" % (m["triangles"], m["wall_s"], m["rss_kib"] / 1024, m.get("t_intersections"),
                                         m.get("frame_ms")))
        else:
            L.append("The mesh of %d triangles failed to build: %s\n" % (m["triangles"], m.get("error")))
    with open(DOC, "w") as f:
        f.write("\n".join(L).rstrip() + "\n")


if __name__ == "__main__":
    main()
