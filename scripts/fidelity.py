#!/usr/bin/env python3
"""Fidelity of vlf's images against the Mitsuba 3 references (issue 4, points 5-6).

For every scene in ../shared/scenes, at three settings (one lower than the
required n=300 m=16, the required one, one higher), build the field with the
default transport (and, at the required setting only, the paper-faithful
`--transport paper --direct field` build), render the first view with each
reconstruction mode (interpolated, nearest, lens), compare each render with
../shared/refs/<scene>.exr through `vlf compare` (error maps too), and write
docs/fidelity.md with the tables and side-by-side images
(docs/images/fidelity/*.png: reference | vlf | FLIP error map).

Run from anywhere; it works from the repository root and reads the shared
folder as ../shared:

    python3 scripts/fidelity.py            # all three settings
    FAST=1 python3 scripts/fidelity.py     # only the required n=300 m=16 column
    FIDELITY_SCENES=/tmp/vlf-classes FAST=1 python3 scripts/fidelity.py   # and the class scenes

Environment (all optional):
    FAST=1            only the required setting
    SETTINGS=a,b,c    settings as NxM, e.g. "150x12,300x16,450x20" (the default)
    REQUIRED=300x16   the setting the target applies to (and the paper build's)
    SCENES=x,y        only these scene names (default: every ../shared/scenes/*.xml with a reference)
    FIDELITY_SCENES=d also the scenes d/*.xml with references d/refs/*.exr (scripts/class_scenes.py)
    VLF=path          use this vlf binary (default: cargo build --release, then target/release/vlf)
    NO_CARGO=1        do not run cargo build (use target/release/vlf as it is)
    WORK=dir          scratch folder for fields and renders (default /tmp/vlf-fidelity)
    KEEP=1            keep the field files (default: each is deleted after its renders)
    DOC_ONLY=1        rewrite docs/fidelity.md from docs/images/fidelity/results.json
"""

import datetime
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from script_common import error_line  # noqa: E402

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SHARED = "../shared"  # relative to the repo root, as the repo sees it
IMG_DIR = "docs/images/fidelity"
DOC = "docs/fidelity.md"
RESULTS = os.path.join(IMG_DIR, "results.json")
MODES = ["interpolated", "nearest", "lens"]
DEFAULT_MODE = "interpolated"
TARGET = 0.05
GOAL = 0.05
# Dark outliers against the reference allowed, as a share of the pixels.
OUTLIER_SHARE = 0.001
VENV = "/tmp/vlf-venv"


def ensure_pil():
    """Re-run this script under a Python that has Pillow (a venv made on demand)."""
    try:
        import PIL  # noqa: F401
        import numpy  # noqa: F401 (dark outliers)
        return
    except ImportError:
        pass
    py = os.path.join(VENV, "bin", "python")
    if os.path.abspath(sys.executable) == os.path.abspath(py):
        sys.exit("Pillow or numpy still missing in %s" % VENV)
    if not os.path.exists(py):
        print("[fidelity] Pillow missing: making %s" % VENV, flush=True)
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    subprocess.check_call([py, "-m", "pip", "install", "-q", "Pillow", "numpy"])
    os.execv(py, [py, os.path.abspath(__file__)] + sys.argv[1:])


def log(msg):
    print("[fidelity %s] %s" % (time.strftime("%H:%M:%S"), msg), flush=True)


def parse_setting(s):
    n, m = s.lower().split("x")
    return int(n), int(m)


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


def run(cmd, logfile):
    """Run cmd, write its combined output to logfile; return (rc, output, wall s, peak RSS KiB)."""
    timefile = logfile + ".time"
    full = ["/usr/bin/time", "-f", "%e %M", "-o", timefile] + cmd
    t0 = time.monotonic()
    p = subprocess.run(full, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.monotonic() - t0
    with open(logfile, "w") as f:
        f.write(" ".join(cmd) + "\n" + p.stdout)
    rss = None
    try:
        with open(timefile) as f:
            parts = f.read().split()
        wall = float(parts[-2])
        rss = int(parts[-1])
    except (OSError, ValueError, IndexError):
        pass
    return p.returncode, p.stdout, wall, rss


def parse_compare(out):
    for line in reversed(out.strip().splitlines()):
        m = re.search(r"rmse=(\S+)\s+relmse=(\S+)\s+flip=(\S+)", line)
        if m:
            return {"rmse": float(m.group(1)), "relmse": float(m.group(2)), "flip": float(m.group(3))}
    return None


def count_dark(ref_png, png):
    """Dark outliers of `png` against the reference (scripts/dark_outliers.py)."""
    import numpy as np  # noqa: F401 (dark_outliers needs it)
    from dark_outliers import dark_against, read
    return len(dark_against(read(ref_png), read(png)))


def parse_coverage(out):
    """The coverage line of `vlf render --stats`: pixels agreeing with exact ray casting and the three kinds
    of disagreement."""
    m = re.search(r"coverage against exact ray casting: (\d+) of (\d+) pixels agree \(([\d.]+)%\); (\d+) see "
                  r"through to a surface behind, (\d+) see one in front, (\d+) another object", out)
    if not m:
        return None
    return {"agree": int(m.group(1)), "pixels": int(m.group(2)), "behind": int(m.group(4)),
            "in_front": int(m.group(5)), "other_object": int(m.group(6))}


def compose(paths, labels, out):
    """Side by side: reference | vlf | error map, each with a caption above."""
    from PIL import Image, ImageDraw

    ims = [Image.open(p).convert("RGB") for p in paths]
    h = max(im.height for im in ims)
    pad, cap = 4, 16
    w = sum(im.width for im in ims) + pad * (len(ims) - 1)
    canvas = Image.new("RGB", (w, h + cap), (255, 255, 255))
    d = ImageDraw.Draw(canvas)
    x = 0
    for im, label in zip(ims, labels):
        canvas.paste(im, (x, cap))
        d.text((x + 3, 2), label, fill=(0, 0, 0))
        x += im.width + pad
    canvas.save(out, optimize=True)


def fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def machine():
    def sh(c):
        try:
            return subprocess.run(c, shell=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                  text=True).stdout.strip()
        except OSError:
            return ""
    return {
        "nproc": sh("nproc"),
        "cpu": sh("lscpu | sed -n 's/^Model name: *//p' | head -1"),
        "mem": sh("free -h | sed -n 's/^Mem: *\\([^ ]*\\).*/\\1/p'"),
        "kernel": platform.release(),
    }


def noise_floor_text():
    path = os.path.join(SHARED, "tools", "README.md")
    try:
        text = open(path).read()
    except OSError:
        return None
    m = re.search(r"Noise in the references:(.*?)(?:\n\n|$)", text, re.S)
    return " ".join(m.group(1).split()) if m else None


def mitsuba_scale_text():
    path = os.path.join(SHARED, "tools", "README.md")
    try:
        text = open(path).read()
    except OSError:
        return None
    m = re.search(r"For scale, Mitsuba 3 itself(.*?)(?:\n\n|$)", text, re.S)
    return ("For scale, Mitsuba 3 itself " + " ".join(m.group(1).split())) if m else None


def main():
    os.chdir(REPO)
    if os.environ.get("DOC_ONLY"):
        with open(RESULTS) as f:
            write_doc(json.load(f))
        log("wrote %s from %s" % (DOC, RESULTS))
        return
    ensure_pil()

    fast = bool(os.environ.get("FAST"))
    required = parse_setting(os.environ.get("REQUIRED", "300x16"))
    settings = [parse_setting(s) for s in os.environ.get("SETTINGS", "150x12,300x16,450x20").split(",")]
    if required not in settings:
        settings.append(required)
    settings.sort()
    if fast:
        settings = [required]
    # (scene name, its XML, its reference EXR and PNG): the public scenes, and
    # those of FIDELITY_SCENES (scripts/class_scenes.py writes them).
    sources = {}
    folders = [(os.path.join(SHARED, "scenes"), os.path.join(SHARED, "refs"))]
    if os.environ.get("FIDELITY_SCENES"):
        extra = os.environ["FIDELITY_SCENES"]
        folders.append((extra, os.path.join(extra, "refs")))
    for scene_dir, ref_dir in folders:
        for f in sorted(os.listdir(scene_dir)):
            if f.endswith(".xml") and os.path.exists(os.path.join(ref_dir, f[:-4] + ".exr")):
                sources[f[:-4]] = (os.path.join(scene_dir, f), os.path.join(ref_dir, f[:-4] + ".exr"),
                                   os.path.join(ref_dir, f[:-4] + ".png"))
    scenes = sorted(sources)
    if os.environ.get("SCENES"):
        wanted = os.environ["SCENES"].split(",")
        scenes = [s for s in scenes if s in wanted]
    work = os.environ.get("WORK", "/tmp/vlf-fidelity")
    os.makedirs(work, exist_ok=True)
    os.makedirs(IMG_DIR, exist_ok=True)
    for f in os.listdir(IMG_DIR):  # stale images from an earlier run
        if f.endswith(".png"):
            os.remove(os.path.join(IMG_DIR, f))
    vlf = vlf_binary(work)

    # the builds: (label, n, m, extra build args)
    builds = []
    for n, m in settings:
        builds.append(("default", n, m, []))
        if (n, m) == required:
            builds.append(("paper", n, m, ["--transport", "paper", "--direct", "field"]))

    started = time.monotonic()
    results = {
        "date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
        "git": os.environ.get("VLF_DESC") or subprocess.run(["git", "describe", "--always", "--dirty"],
                                                            stdout=subprocess.PIPE, text=True).stdout.strip(),
        "machine": machine(),
        "loadavg_start": os.getloadavg()[0],
        "fast": fast,
        "required": list(required),
        "settings": [list(s) for s in settings],
        "modes": MODES,
        "command": ("FIDELITY_SCENES=%s " % os.environ["FIDELITY_SCENES"] if os.environ.get("FIDELITY_SCENES")
                    else "") + ("FAST=1 " if fast else "") + "python3 scripts/fidelity.py",
        "class_scenes": sorted(s for s in scenes if not sources[s][0].startswith(SHARED)),
        "noise_floor": noise_floor_text(),
        "mitsuba_scale": mitsuba_scale_text(),
        "scenes": {},
    }
    total = len(scenes) * len(builds)
    done = 0
    for scene in scenes:
        xml, ref, ref_png = sources[scene]
        rows = []
        for label, n, m, extra in builds:
            done += 1
            tag = "%s_n%d_m%d_%s" % (scene, n, m, label)
            field = os.path.join(work, tag + ".vlf")
            log("(%d/%d) build %s n=%d m=%d %s  [%.0f s elapsed]"
                % (done, total, scene, n, m, label, time.monotonic() - started))
            rc, out, wall, rss = run([vlf, "build", xml, "-n", str(n), "-m", str(m), "-o", field, "--stats"]
                                     + extra, os.path.join(work, tag + ".build.log"))
            row = {"scene": scene, "n": n, "m": m, "build": label, "args": extra, "build_rc": rc,
                   "build_s": wall, "build_rss_kib": rss, "modes": {}}
            mt = re.search(r"([\d.]+) bytes per T-intersection", out)
            row["bytes_per_t"] = float(mt.group(1)) if mt else None
            mt = re.search(r"T-intersections[ :=]+(\d+)", out)
            row["t_intersections"] = int(mt.group(1)) if mt else None
            mt = re.search(r"\((\d+) cycles\)", out)
            row["cycles"] = int(mt.group(1)) if mt else None
            if rc != 0:
                log("  build FAILED (rc %d), see %s.build.log" % (rc, os.path.join(work, tag)))
                row["error"] = error_line(out, rc)
                rows.append(row)
                continue
            log("  built in %.1f s, peak %s MiB" % (wall, fmt(rss and rss / 1024, ".0f")))
            for mode in MODES:
                rtag = tag + "_" + mode
                exr = os.path.join(work, rtag + ".exr")
                png = os.path.join(work, rtag + ".png")
                err = os.path.join(work, rtag + "_err.png")
                res = {}
                rrc, rout, rwall, _ = run([vlf, "render", field, "-o", exr, "--view", "0",
                                           "--reconstruction", mode], os.path.join(work, rtag + ".render.log"))
                res["render_s"] = rwall
                if rrc != 0:
                    res["error"] = error_line(rout, rrc)
                    log("  %-12s render FAILED: %s" % (mode, res["error"]))
                    row["modes"][mode] = res
                    continue
                run([vlf, "render", field, "-o", png, "--view", "0", "--reconstruction", mode],
                    os.path.join(work, rtag + ".png.log"))
                crc, cout, _, _ = run([vlf, "compare", ref, exr, "--error-map", err],
                                      os.path.join(work, rtag + ".compare.log"))
                metrics = parse_compare(cout) if crc == 0 else None
                if metrics is None:
                    res["error"] = "compare failed: " + error_line(cout, crc)
                    log("  %-12s compare FAILED" % mode)
                    row["modes"][mode] = res
                    continue
                res.update(metrics)
                try:
                    res["dark_outliers"] = count_dark(ref_png, png)
                except Exception as e:  # noqa: BLE001 (a count must not lose the numbers)
                    log("  dark outliers for %s failed: %s" % (rtag, e))
                if mode == DEFAULT_MODE:
                    _, sout, _, _ = run([vlf, "render", field, "-o", png, "--view", "0", "--stats",
                                         "--frames", "1"], os.path.join(work, rtag + ".stats.log"))
                    res["coverage"] = parse_coverage(sout)
                image = rtag + ".png"
                try:
                    title = "vlf n=%d m=%d %s, %s" % (n, m, label, mode)
                    compose([ref_png, png, err],
                            ["reference (Mitsuba 3)", title, "FLIP %.4f" % metrics["flip"]],
                            os.path.join(IMG_DIR, image))
                    res["image"] = image
                except Exception as e:  # a missing PNG must not lose the numbers
                    log("  image for %s failed: %s" % (rtag, e))
                row["modes"][mode] = res
                log("  %-12s rmse=%.5f relmse=%.5f flip=%.4f" % (mode, res["rmse"], res["relmse"], res["flip"]))
            if not os.environ.get("KEEP"):
                try:
                    os.remove(field)
                except OSError:
                    pass
            rows.append(row)
        results["scenes"][scene] = rows
        # save as we go: a long run that dies still leaves its numbers
        results["total_s"] = time.monotonic() - started
        with open(RESULTS, "w") as f:
            json.dump(results, f, indent=1)
        write_doc(results)
    results["total_s"] = time.monotonic() - started
    with open(RESULTS, "w") as f:
        json.dump(results, f, indent=1)
    write_doc(results)
    log("wrote %s and %d images in %s (%.0f s)" % (DOC, len([f for f in os.listdir(IMG_DIR) if f.endswith(".png")]),
                                                  IMG_DIR, results["total_s"]))


def write_doc(r):
    req = tuple(r["required"])
    L = []
    L.append("# Fidelity: vlf against Mitsuba 3\n")
    L.append("Generated by `scripts/fidelity.py` on %s (engine `%s`, %.0f min run). "
             "Regenerate this page, its tables and every image under `docs/images/fidelity/` "
             "from the repository root with:\n" % (r["date"], r["git"], r.get("total_s", 0) / 60))
    L.append("    python3 scripts/fidelity.py\n")
    L.append("(`FAST=1 python3 scripts/fidelity.py` runs only the n = %d, m = %d column; this page was made with "
             "`%s`.) The raw numbers are in `docs/images/fidelity/results.json`.\n" % (req[0], req[1], r["command"]))
    mc = r["machine"]
    L.append("Machine: %s cores (%s), %s memory, shared with other engineers compiling (1-minute load average "
             "%.1f at the start): build times are from a %s-core machine and noisy.\n"
             % (mc["nproc"], mc["cpu"], mc["mem"], r["loadavg_start"], mc["nproc"]))
    L.append("What each run does: `vlf build SCENE -n N -m M` with the default transport (smooth gather, sampled "
             "first bounce) at each setting, plus the paper-faithful build `--transport paper --direct field` at "
             "n = %d, m = %d; then `vlf render FIELD --view 0 --reconstruction MODE` for each mode "
             "(`interpolated` is the default; `nearest` is the paper's nearest-ray look-up; `lens` is the paper's "
             "lens-and-image-plane eye), and `vlf compare ../shared/refs/SCENE.exr RENDER.exr --error-map MAP.png`. "
             "RMSE and relMSE are on linear radiance, FLIP is mean LDR-FLIP on clamped sRGB (lower is better "
             "for all three). Build time is wall-clock seconds of `vlf build` (rasterise, propagate, save); "
             "peak is its maximum resident memory.\n" % req)

    L.append("## Target\n")
    L.append("Mean FLIP <= %.2f on every scene at n = %d, m = %d with the default mode (`%s`, default "
             "transport)%s. Nothing is tuned per scene: every scene is built and rendered with "
             "the same defaults.\n" % (TARGET, req[0], req[1], DEFAULT_MODE,
                                        "" if GOAL == TARGET else ", on the way to %.2f" % GOAL))
    L.append("Where the dark outliers lay (closed rooms, the class scenes): on silhouettes against black, the "
             "turned-away faces of boxes of shared vertices and the rims of mirrors, where one ray per pixel (at "
             "the pixel's centre) is aliased against the reference's area-filtered pixels. The default frame "
             "now averages each pixel on an edge (a neighbour sees another primitive and differs in luminance "
             "by over 25%, or by over 50% on one primitive) over its centre ray and 4 more spread over the "
             "pixel (`--edge-samples`, 0 for one ray per pixel). The coverage column (pixel centres against "
             "exact ray casting) shows how few pixels see a wrong surface.\n")
    if r.get("noise_floor"):
        L.append("Noise floor (from `../shared/tools/README.md`): \"%s\"\n" % r["noise_floor"])
    if r.get("mitsuba_scale"):
        L.append("Scale (same file): \"%s\"\n" % r["mitsuba_scale"])
    L.append("Dark outliers: pixels of the default image under half the reference's 3 x 3 median where that "
             "median is not dark (`python3 scripts/dark_outliers.py --reference REF.png IMAGE.png`): black "
             "speckles and dark dashes; the goal is at most %.1f%% of the pixels (a count over it is marked "
             "**over**). Coverage: the first surface the "
             "default eye finds at each pixel against exact ray casting over the same primitives (`vlf render "
             "--stats`): pixels that agree, and those where the eye sees through to a surface behind.\n"
             % (100 * OUTLIER_SHARE))
    if r.get("class_scenes"):
        L.append("Scenes named `class_*` are not public: `python3 scripts/class_scenes.py` generates them (one "
                 "per class of the public scenes: a dense mesh with given normals and a box without normals, a "
                 "closed room from a corner at fov 76 with a mirror torus mesh and glossy spheres, a mirror "
                 "icosphere mesh behind a thin lens close to a sphere) with Mitsuba 3 references at 1024 spp; "
                 "nothing in vlf was tuned on them (target on unseen scenes: FLIP 0.06).\n")
    L.append("| scene | FLIP, n = %d m = %d, %s | target %.2f | dark outliers | coverage | seen through |"
             % (req[0], req[1], DEFAULT_MODE, TARGET))
    L.append("|---|---|---|---|---|---|")
    flips = []
    for scene, rows in r["scenes"].items():
        f = None
        res = {}
        for row in rows:
            if (row["n"], row["m"]) == req and row["build"] == "default":
                res = row["modes"].get(DEFAULT_MODE, {})
                f = res.get("flip")
        if f is None:
            L.append("| %s | n/a (failed) | missed | | | |" % scene)
            continue
        flips.append(f)
        t = "met (%.4f below)" % (TARGET - f) if f <= TARGET else "**missed** by %.4f (%.0f%% over)" % (
            f - TARGET, 100 * (f - TARGET) / TARGET)
        dark = res.get("dark_outliers")
        cov = res.get("coverage")
        pixels = cov["pixels"] if cov else None
        dark_cell = "n/a" if dark is None else "%d (%.3f%%)" % (dark, 100.0 * dark / pixels) if pixels else "%d" % dark
        if dark is not None and pixels and dark > OUTLIER_SHARE * pixels:
            dark_cell += " **over**"
        cov_cell = "n/a" if not cov else "%.2f%%" % (100.0 * cov["agree"] / cov["pixels"])
        through = "n/a" if not cov else "%d" % cov["behind"]
        L.append("| %s | %.4f | %s | %s | %s | %s |" % (scene, f, t, dark_cell, cov_cell, through))
    if flips:
        ok = all(f <= TARGET for f in flips) and len(flips) == len(r["scenes"])
        L.append("\nAll scenes meet the target: **%s** (mean over scenes %.4f, worst %.4f).\n"
                 % ("yes" if ok else "no", sum(flips) / len(flips), max(flips)))

    # FLIP of every build and mode at a glance
    cols = [(row["n"], row["m"], row["build"]) for row in next(iter(r["scenes"].values()), [])]
    if cols:
        L.append("FLIP at a glance (rows: scene and mode; columns: build setting; lower is better):\n")
        L.append("| scene | mode | " + " | ".join("n=%d m=%d %s" % c for c in cols) + " |")
        L.append("|---|---|" + "---|" * len(cols))
        for scene, rows in r["scenes"].items():
            by = {(row["n"], row["m"], row["build"]): row for row in rows}
            for mode in r["modes"]:
                cells = []
                for c in cols:
                    f = by.get(c, {}).get("modes", {}).get(mode, {}).get("flip")
                    cells.append("n/a" if f is None else "%.4f" % f)
                L.append("| %s | %s | %s |" % (scene, mode, " | ".join(cells)))
        L.append("")

    for scene, rows in r["scenes"].items():
        L.append("## %s\n" % scene)
        L.append("| n | m | build | build s | peak MiB | bytes/T | mode | RMSE | relMSE | FLIP |")
        L.append("|---|---|---|---|---|---|---|---|---|---|")
        for row in rows:
            bl = "default" if row["build"] == "default" else "paper (`%s`)" % " ".join(row["args"])
            rss = row["build_rss_kib"] / 1024 if row.get("build_rss_kib") else None
            if row["build_rc"] != 0:
                L.append("| %d | %d | %s | %s | %s | | build failed: %s | | | |"
                         % (row["n"], row["m"], bl, fmt(row["build_s"], ".1f"), fmt(rss, ".0f"),
                            row.get("error", "").replace("|", "/")))
                continue
            for mode in r["modes"]:
                res = row["modes"].get(mode, {})
                name = "**%s**" % mode if mode == DEFAULT_MODE else mode
                if "flip" not in res:
                    L.append("| %d | %d | %s | %s | %s | %s | %s | failed: %s | | |"
                             % (row["n"], row["m"], bl, fmt(row["build_s"], ".1f"), fmt(rss, ".0f"),
                                fmt(row.get("bytes_per_t"), ".1f"), name, res.get("error", "").replace("|", "/")))
                    continue
                L.append("| %d | %d | %s | %s | %s | %s | %s | %.5f | %.5f | %.4f |"
                         % (row["n"], row["m"], bl, fmt(row["build_s"], ".1f"), fmt(rss, ".0f"),
                            fmt(row.get("bytes_per_t"), ".1f"), name, res["rmse"], res["relmse"], res["flip"]))
        L.append("")
        L.append("Images (reference | vlf | FLIP error map):\n")
        for row in rows:
            for mode in r["modes"]:
                res = row["modes"].get(mode, {})
                if res.get("image"):
                    L.append("n = %d, m = %d, %s build, `%s` (FLIP %.4f):\n" % (row["n"], row["m"], row["build"],
                                                                               mode, res["flip"]))
                    L.append("![%s](images/fidelity/%s)\n" % (res["image"], res["image"]))
    with open(DOC, "w") as f:
        f.write("\n".join(L).rstrip() + "\n")


if __name__ == "__main__":
    main()
