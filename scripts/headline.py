#!/usr/bin/env python3
"""Issue 18 point 5: vlf against the best alternative for a new view, a path
tracer with a denoiser, on every public scene, in one run.

For each of ../shared/scenes/{paper_a_front,paper_a_inside,meshes_lens,
knot_box,closed_room,near_lens}.xml, one after the other:
  - the vlf build at n = 300, m = 16 (wall time and peak resident memory,
    /usr/bin/time -v),
  - vlf's default frame of the scene's first view, `vlf render FIELD -o X.exr
    --stats --frames FRAMES`, in VLF_ROUNDS rounds (default 3) placed between
    the Mitsuba runs below (so that the machine's slow spells fall on both);
    the fastest round counts, and the EXR vlf writes is scored against
    ../shared/refs/SCENE.exr by ../shared/tools/fidelity.py,
  - plain Mitsuba 3's FLIP-against-time curve (scripts/mitsuba_curve.py,
    `scalar_rgb`, 4, 8, 16, ... spp until it reaches vlf's FLIP or
    PLAIN_MAX_SPP, scored by fidelity.py),
  - Mitsuba 3 + Intel Open Image Denoise (../shared/tools/mitsuba_oidn_curve.py:
    albedo and normal guides, its time includes the denoise) at 1, 2, 4, ...
    spp up to DENOISE_MAX_SPP, stopped at the first point at or below vlf's FLIP;
then, for each path tracer, the time it needs to reach vlf's FLIP
(log time against log FLIP, interpolated between the bracketing points;
beyond the last point extrapolated from the last two, and said so), its ratio
to vlf's frame time, and the views that pay back the build
(build s / (path tracer s per view - vlf frame s)).

Writes docs/images/performance/headline.json and the section "Against the
denoised path tracer (issue 18 point 5)" of docs/performance.md (only that
section; the rest of the page is left as it is, and scripts/performance.py
appends this section from the JSON when it rewrites the page).

    python3 scripts/headline.py            # or: HEADLINE_ONLY=1 python3 scripts/performance.py
    DOC_ONLY=1 python3 scripts/headline.py # rewrite the section from headline.json

Environment (all optional): SCENES=paper_a_front,... (a subset; the JSON keeps
the other scenes of an earlier run), VLF (the binary, default
target/release/vlf, copied into WORK), FIDELITY_VENV (default
/tmp/fidelity-venv: python with mitsuba, pyoidn, numpy, imageio, openexr,
flip-evaluator), SETTING=300x16, FRAMES=5, VLF_ROUNDS=3, PLAIN_MAX_SPP=512,
PLAIN_REPEATS=1, DENOISE_MAX_SPP=64, WORK=/tmp/vlf-headline.
Exit status 2 with a message naming what is missing when the venv, mitsuba
or pyoidn are absent.
"""

import datetime
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import performance as perf  # noqa: E402  (build, timed, sh)

REPO = perf.REPO
SCENES = ["paper_a_front", "paper_a_inside", "meshes_lens", "knot_box", "closed_room", "near_lens"]
TOOLS = "../shared/tools"
JSON = os.path.join(perf.IMG_DIR, "headline.json")
TITLE = "## Against the denoised path tracer (issue 18 point 5)"
TARGET_RATIO = 1000
ENV_KEYS = ("SCENES", "SETTING", "FRAMES", "VLF_ROUNDS", "PLAIN_MAX_SPP", "PLAIN_REPEATS", "DENOISE_MAX_SPP")


def log(msg):
    print("[headline %s] %s" % (time.strftime("%H:%M:%S"), msg), flush=True)


def venv_python():
    """The venv's python, or exit 2 naming what is missing."""
    venv = os.environ.get("FIDELITY_VENV", "/tmp/fidelity-venv")
    py = os.path.join(venv, "bin", "python")
    if not os.path.exists(py):
        print("headline: no venv at %s (FIDELITY_VENV): create it with `python3 -m venv %s && %s -m pip install "
              "numpy imageio openexr flip-evaluator mitsuba pyoidn`" % (venv, venv, py), file=sys.stderr)
        sys.exit(2)
    missing = []
    for mod, pkg in (("mitsuba", "mitsuba"), ("pyoidn", "pyoidn"), ("numpy", "numpy"), ("imageio", "imageio"),
                     ("OpenEXR", "openexr"), ("flip_evaluator", "flip-evaluator")):
        if subprocess.run([py, "-c", "import " + mod], stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL).returncode != 0:
            missing.append(pkg)
    for tool in ("fidelity.py", "mitsuba_oidn_curve.py"):
        if not os.path.exists(os.path.join(TOOLS, tool)):
            missing.append(os.path.join(TOOLS, tool))
    if missing:
        print("headline: missing in %s: %s (install with `%s -m pip install %s`)" % (
            venv, ", ".join(missing), py, " ".join(m for m in missing if "/" not in m)), file=sys.stderr)
        sys.exit(2)
    return venv, py


def score(py, ref, img):
    out = subprocess.run([py, os.path.join(TOOLS, "fidelity.py"), ref, img], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True).stdout
    m = re.search(r"rmse=(\S+)\s+relmse=(\S+)\s+flip=(\S+)", out)
    return {"rmse": float(m.group(1)), "relmse": float(m.group(2)), "flip": float(m.group(3))} if m else None


def vlf_frame(vlf, field, work, tag, frames):
    """One round of `vlf render FIELD -o X.exr --stats --frames N` (the scene's first view, every default)."""
    exr = os.path.join(work, tag + ".exr")
    r = perf.timed([vlf, "render", field, "-o", exr, "--stats", "--frames", str(frames)],
                   os.path.join(work, tag + ".render.log"))
    d = {"rc": r["rc"], "wall_s": r["wall"], "exr": exr}
    m = re.search(r"^frame:\s*([\d.]+)\s*ms", r["out"], re.M)
    if m:
        d["frame_ms"] = float(m.group(1))
    d["stats_lines"] = [l for l in r["out"].splitlines() if re.match(r"\s*(load|first frame|frame|marches)", l)]
    if r["rc"] != 0:
        d["error"] = perf.error_line(r["out"], r["rc"])
    log("  vlf frame %s ms" % d.get("frame_ms"))
    return d


def plain_curve(py, venv, vlf, scene, ref, flip, work):
    js = os.path.join(work, "plain.json")
    cmd = [sys.executable, "scripts/mitsuba_curve.py", "--scene", scene, "--ref", ref, "--fidelity", "--spp", "4",
           "--max-spp", os.environ.get("PLAIN_MAX_SPP", "512"), "--repeats", os.environ.get("PLAIN_REPEATS", "1"),
           "--json", js]
    if flip is not None:
        cmd += ["--reach", str(flip)]
    env = dict(os.environ, VLF=vlf, MITSUBA_VENV=venv, MITSUBA_VARIANT="scalar_rgb", WORK=work)
    log("  plain Mitsuba: " + " ".join(cmd[1:]))
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with open(js) as f:
            res = json.load(f)
    except (OSError, ValueError):
        res = {"ok": False, "points": [], "error": perf.error_line(p.stdout, p.returncode)}
    res["max_spp"] = int(os.environ.get("PLAIN_MAX_SPP", "512"))
    return res


def denoised_curve(py, scene, ref, flip):
    """mitsuba_oidn_curve.py's points, stopped once one is at or below `flip`."""
    top = int(os.environ.get("DENOISE_MAX_SPP", "64"))
    cmd = [py, os.path.join(TOOLS, "mitsuba_oidn_curve.py"), scene, ref, str(top)]
    log("  denoised: " + " ".join(cmd[1:]))
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pts, other = [], []
    for line in p.stdout:
        f = line.split()
        if len(f) == 6 and f[0].isdigit():
            pt = {"spp": int(f[0]), "seconds": float(f[1]), "denoise_s": float(f[2]), "rmse": float(f[3]),
                  "relmse": float(f[4]), "flip": float(f[5])}
            pts.append(pt)
            log("    %4d spp %7.2f s (denoise %.2f s) flip %.4f" % (pt["spp"], pt["seconds"], pt["denoise_s"],
                                                                   pt["flip"]))
            if flip is not None and pt["flip"] <= flip:
                p.kill()
                break
        else:
            other.append(line.rstrip())
    p.wait()
    res = {"ok": bool(pts), "points": pts, "max_spp": top}
    if not pts:
        res["error"] = perf.error_line("\n".join(other), p.returncode)
    return res


def reach(points, flip):
    """(seconds, kind, spp bracket): the time to reach `flip`, log time against log FLIP between the two
    sample counts that bracket it (points in order of spp, so that a noisy time cannot reorder them).
    kind: 'interpolated'; 'at most' (the first point is already at or below); 'extrapolated' (beyond
    the last point: the spp that log FLIP against log spp of the last two points gives, at the last
    point's seconds per spp; None when the last two do not fall)."""
    pts = sorted([p for p in points if p.get("flip") is not None], key=lambda p: p["spp"])
    if not pts or flip is None:
        return None, None, None
    if pts[0]["flip"] <= flip:
        return pts[0]["seconds"], "at most", [pts[0]["spp"]]
    for a, b in zip(pts, pts[1:]):
        if b["flip"] <= flip < a["flip"]:
            u = (math.log(flip) - math.log(a["flip"])) / (math.log(b["flip"]) - math.log(a["flip"]))
            return math.exp(math.log(a["seconds"]) + u * (math.log(b["seconds"]) - math.log(a["seconds"]))), \
                "interpolated", [a["spp"], b["spp"]]
    if len(pts) >= 2 and pts[-1]["flip"] < pts[-2]["flip"]:
        a, b = pts[-2], pts[-1]
        slope = (math.log(b["spp"]) - math.log(a["spp"])) / (math.log(b["flip"]) - math.log(a["flip"]))
        spp = math.exp(math.log(b["spp"]) + slope * (math.log(flip) - math.log(b["flip"])))
        return b["seconds"] * spp / b["spp"], "extrapolated", [b["spp"], spp]
    return None, "not reached", [pts[-1]["spp"]]


def verdicts(s):
    """Adds, per path tracer, the time to vlf's FLIP, the ratio to vlf's frame and the views to pay back."""
    v = s.get("vlf", {})
    frame_s = v.get("frame_ms") and v["frame_ms"] / 1000
    flip = v.get("flip")
    build_s = s.get("build", {}).get("wall_s")
    for key in ("plain", "denoised"):
        c = s.get(key)
        if not c:
            continue
        secs, kind, spp = reach(c.get("points", []), flip)
        c.update({"reach_s": secs, "reach_kind": kind, "reach_spp": spp})
        if secs and frame_s:
            c["ratio"] = secs / frame_s
            c["views_to_pay_back"] = (math.ceil(build_s / (secs - frame_s)) if build_s and secs > frame_s
                                      else None)


def machine():
    model = perf.sh("lscpu | sed -n 's/^Model name: *//p'")
    return {"nproc": perf.sh("nproc"), "model": model, "loadavg_start": list(os.getloadavg()),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "git": os.environ.get("VLF_DESC") or perf.sh("git describe --always --dirty"),
            "free": perf.sh("free -h | sed -n 2p"),
            "engine_dirty": bool(perf.sh("git status --porcelain -- src Cargo.toml Cargo.lock"))}


def run_scene(name, vlf, venv, py, work, n, m, frames, rounds):
    scene, ref = "../shared/scenes/%s.xml" % name, "../shared/refs/%s.exr" % name
    log("%s: build n=%d m=%d" % (name, n, m))
    s = {"scene": scene, "reference": ref, "loadavg_start": os.getloadavg()[0]}
    b = perf.build(vlf, scene, n, m, work, name)
    s["build"] = {k: b.get(k) for k in ("n", "m", "rc", "wall_s", "rss_kib", "engine_total_s", "cycles",
                                        "file_bytes", "error")}
    if b["rc"] != 0:
        return s
    runs = []

    def frame_round():
        runs.append(vlf_frame(vlf, b["field"], work, "%s_%d" % (name, len(runs)), frames))

    frame_round()
    c = score(py, ref, runs[0]["exr"]) if runs[0]["rc"] == 0 else None
    flip = c and c["flip"]
    log("  vlf FLIP %s" % flip)
    s["plain"] = plain_curve(py, venv, vlf, scene, ref, flip, work)
    if rounds > 1:
        frame_round()
    s["denoised"] = denoised_curve(py, scene, ref, flip)
    while len(runs) < rounds:
        frame_round()
    ok = [r for r in runs if "frame_ms" in r]
    best = min(ok, key=lambda r: r["frame_ms"]) if ok else runs[-1]
    s["vlf"] = {"frame_ms": best.get("frame_ms"), "all_frame_ms": [r.get("frame_ms") for r in runs],
                "frames": frames, "stats_lines": best.get("stats_lines"), "error": best.get("error")}
    if c:
        s["vlf"].update(c)
    os.remove(b["field"])
    verdicts(s)
    for key in ("plain", "denoised"):
        log("  %s: %s s (%s) to FLIP %s, ratio %s" % (key, s[key].get("reach_s"), s[key].get("reach_kind"), flip,
                                                      s[key].get("ratio")))
    return s


def main():
    os.chdir(REPO)
    if os.environ.get("DOC_ONLY"):
        with open(JSON) as f:
            r = json.load(f)
        for s in r["scenes"].values():
            verdicts(s)
        with open(JSON, "w") as f:
            json.dump(r, f, indent=1)
        update_doc(r)
        return
    venv, py = venv_python()
    work = os.environ.get("WORK", "/tmp/vlf-headline")
    os.makedirs(work, exist_ok=True)
    os.makedirs(perf.IMG_DIR, exist_ok=True)
    n, m = perf.env_setting("SETTING", "300x16")
    frames, rounds = int(os.environ.get("FRAMES", "5")), int(os.environ.get("VLF_ROUNDS", "3"))
    src = os.path.abspath(os.environ.get("VLF", os.path.join(REPO, "target", "release", "vlf")))
    if not os.path.exists(src):
        print("headline: no vlf binary at %s (build with cargo build --release, or set VLF)" % src, file=sys.stderr)
        sys.exit(2)
    vlf = os.path.join(work, "vlf")
    shutil.copy2(src, vlf)
    names = os.environ.get("SCENES", ",".join(SCENES)).split(",")
    try:
        with open(JSON) as f:
            old = json.load(f)
    except (OSError, ValueError):
        old = {}
    res = {"machine": machine(), "setting": [n, m], "frames": frames, "vlf_rounds": rounds,
           "plain_repeats": int(os.environ.get("PLAIN_REPEATS", "1")),
           "mitsuba_version": perf.sh("%s -c 'import mitsuba; print(mitsuba.__version__)'" % py),
           "pyoidn_version": perf.sh("%s -m pip show pyoidn 2>/dev/null | sed -n 's/^Version: //p'" % py),
           "command": "".join("%s=%s " % (k, os.environ[k]) for k in ENV_KEYS if os.environ.get(k)) +
           "python3 scripts/headline.py",
           "scenes": {k: v for k, v in old.get("scenes", {}).items() if k not in names},
           "order": names}
    log("machine: %s" % res["machine"])
    started = time.monotonic()
    for name in names:
        res["scenes"][name] = run_scene(name, vlf, venv, py, work, n, m, frames, rounds)
        res["scenes"][name]["run"] = {"date": res["machine"]["date"], "git": res["machine"]["git"],
                                      "command": res["command"]}
        res["total_s"] = time.monotonic() - started
        with open(JSON, "w") as f:
            json.dump(res, f, indent=1)
        update_doc(res)
    log("wrote %s and the section of %s (%.0f s)" % (JSON, perf.DOC, res["total_s"]))


def fmt_s(x):
    return "n/a" if x is None else ("%.0f s" % x if x >= 100 else "%.2f s" % x if x < 10 else "%.1f s" % x)


def reach_cell(c):
    if not c or not c.get("points"):
        return "not run (%s)" % (c or {}).get("error", "no points")
    kind, secs, spp = c.get("reach_kind"), c.get("reach_s"), c.get("reach_spp") or []
    if kind == "interpolated":
        return "%s (%d-%d spp)" % (fmt_s(secs), spp[0], spp[1])
    if kind == "at most":
        return "<= %s (already at %d spp)" % (fmt_s(secs), spp[0])
    if kind == "extrapolated":
        return "~%s extrapolated (~%.0f spp; not reached up to %d spp)" % (fmt_s(secs), spp[1], spp[0])
    return "not reached up to %s spp" % (spp[0] if spp else c.get("max_spp"))


def ratio_cell(c):
    if not c or c.get("ratio") is None:
        return "n/a"
    pre = {"at most": "<= ", "extrapolated": "~"}.get(c.get("reach_kind"), "")
    return "%s%.0fx" % (pre, c["ratio"])


def section(r):
    """The doc section, from headline.json's contents."""
    mc = r["machine"]
    L = [TITLE + "\n"]
    L.append("Generated by `scripts/headline.py` (run as `%s`, or `HEADLINE_ONLY=1 python3 scripts/performance.py`) "
             "on %s, engine `%s`%s, %s scenes in %.0f min. Machine: %s cores, %s, 1/5/15-minute load average "
             "%s at the start (the machine is shared with other engineers' builds and timings, so the times are "
             "noisy and slow against a quiet machine; within each scene vlf and Mitsuba alternate; scenes from an "
             "earlier run are marked in the list of curves below). Mitsuba %s (`scalar_rgb`), pyoidn %s.\n" % (
                 r["command"], mc["date"], mc["git"],
                 {True: " (engine sources modified)", False: " (engine sources as committed; -dirty is scripts/docs)"}.get(
                     mc.get("engine_dirty"), ""), len(r.get("order") or r["scenes"]), r.get("total_s", 0) / 60, mc["nproc"],
                 mc["model"], " / ".join("%.1f" % x for x in mc["loadavg_start"]), r.get("mitsuba_version"),
                 r.get("pyoidn_version") or "?"))
    L.append("Per scene, in this order: the vlf build at n = %d, m = %d (wall, peak resident memory); vlf's default "
             "frame of the scene's first view (`vlf render FIELD -o X.exr --stats --frames %d`, the fastest of %d "
             "rounds placed before, between and after the two Mitsuba curves), its FLIP against the scene's "
             "reference by `../shared/tools/fidelity.py` on the EXR vlf wrote; plain Mitsuba 3 "
             "(`scripts/mitsuba_curve.py --fidelity`, 4, 8, 16, ... spp until it reaches vlf's FLIP, one render "
             "per count, render time only, scored by fidelity.py); Mitsuba 3 + Open Image Denoise "
             "(`../shared/tools/mitsuba_oidn_curve.py`: albedo and normal guides, a path integrator with "
             "`max_depth` -1, time = render + denoise, 1, 2, 4, ... spp, stopped at the first count at or below "
             "vlf's FLIP). The time to vlf's FLIP is interpolated in log time against log FLIP between the "
             "bracketing counts; where the curve stops above vlf's FLIP, the spp it would need is extrapolated "
             "from its last two points (log FLIP against log spp), at the last point's seconds per spp, and "
             "marked so. Ratio = that time / vlf's frame time; views to pay back = build s / "
             "(path tracer s per view - vlf frame s), rounded up.\n" % (
                 r["setting"][0], r["setting"][1], r["frames"], r["vlf_rounds"]))
    L.append("| scene | vlf FLIP | vlf frame ms | build s (peak MiB) | plain Mitsuba to vlf's FLIP | ratio | "
             "denoised to vlf's FLIP | **ratio** | views to pay back (plain / denoised) |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    order = [s for s in SCENES if s in r["scenes"]] + [s for s in r["scenes"] if s not in SCENES]
    missing = [s for s in SCENES if s not in r["scenes"]]
    for name in order:
        s = r["scenes"][name]
        b, v = s.get("build", {}), s.get("vlf", {})
        if b.get("rc") not in (0, None) or not v:
            L.append("| `%s` | build failed: %s | | | | | | | |" % (name, b.get("error")))
            continue
        pay = " / ".join(str(s.get(k, {}).get("views_to_pay_back") or "n/a") for k in ("plain", "denoised"))
        L.append("| `%s` | %s | %s | %.1f (%.0f) | %s | %s | %s | **%s** | %s |" % (
            name, "%.4f" % v["flip"] if v.get("flip") is not None else "n/a",
            "%.1f" % v["frame_ms"] if v.get("frame_ms") else "n/a", b.get("wall_s") or 0,
            (b.get("rss_kib") or 0) / 1024, reach_cell(s.get("plain")), ratio_cell(s.get("plain")),
            reach_cell(s.get("denoised")), ratio_cell(s.get("denoised")), pay))
    L.append("")
    if missing:
        L.append("Not measured in this run: %s.\n" % ", ".join("`%s`" % x for x in missing))
    pf = r["scenes"].get("paper_a_front", {}).get("denoised", {})
    if pf.get("ratio") is not None:
        ok = pf["ratio"] >= TARGET_RATIO and pf.get("reach_kind") in ("interpolated", "extrapolated")
        L.append("Issue 18's target, at least %dx against the denoised path tracer on `paper_a_front`: **%s** "
                 "(%s).\n" % (TARGET_RATIO, "met" if ok else "missed", ratio_cell(pf)))
    L.append("The curves (seconds, FLIP per spp):\n")
    for name in order:
        s = r["scenes"][name]
        rows = []
        for key, label in (("plain", "plain"), ("denoised", "denoised")):
            pts = s.get(key, {}).get("points", [])
            if pts:
                rows.append("%s %s" % (label, ", ".join("%d: %.2f s %.4f" % (p["spp"], p["seconds"], p["flip"])
                                                         for p in pts if p.get("flip") is not None)))
        v, run = s.get("vlf", {}), s.get("run", {})
        other = (" [from an earlier run: %s, `%s`, 1-minute load %.1f]" % (run.get("date"), run.get("command"),
                                                                            s.get("loadavg_start", 0))
                 if run and run.get("date") != mc["date"] else " [1-minute load %.1f]" % s.get("loadavg_start", 0))
        L.append("- `%s`%s (vlf frames %s ms): %s" % (name, other, ", ".join("%.1f" % x if x else "n/a" for x in
                                                                            v.get("all_frame_ms", [])),
                                                     "; ".join(rows)))
    L.append("\nRaw numbers: `docs/images/performance/headline.json`.\n")
    return "\n".join(L)


def update_doc(r):
    """Replaces (or appends) only this section of docs/performance.md."""
    try:
        with open(perf.DOC) as f:
            doc = f.read()
    except OSError:
        doc = ""
    sec = section(r).rstrip() + "\n"
    i = doc.find(TITLE)
    if i < 0:
        doc = doc.rstrip() + "\n\n" + sec
    else:
        j = doc.find("\n## ", i + len(TITLE))
        doc = doc[:i] + sec + (doc[j:] if j >= 0 else "")
    with open(perf.DOC, "w") as f:
        f.write(doc)


if __name__ == "__main__":
    main()
