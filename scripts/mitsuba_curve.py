#!/usr/bin/env python3
"""Mitsuba 3's FLIP-against-time curve on paper_a_front (or --scene), measured on this machine.

Installs `mitsuba` from PyPI into /tmp/mitsuba-venv if it is missing, renders
../shared/scenes/paper_a_front.xml with the `llvm_ad_rgb` variant if it works
here (probed in a child process, since a failing LLVM back end aborts the
process) and otherwise `scalar_rgb`, at 4, 16, 64 and 128 samples per pixel,
timing each `mi.render` call (scene loading excluded; the fastest of --repeats
renders, default 2, since the machine is shared), compares each EXR with
../shared/refs/paper_a_front.exr through `vlf compare`, and prints a table of
spp, seconds and FLIP.

    python3 scripts/mitsuba_curve.py [--spp 4,16,64,128] [--reach FLIP] [--repeats 2] [--json OUT.json]
                                     [--scene S.xml --ref R.exr] [--fidelity]

--scene/--ref render another scene against its reference (default the demo);
--fidelity scores with ../shared/tools/fidelity.py in the venv instead of
`vlf compare` (the yardstick scripts/headline.py uses for every curve).

--reach F keeps doubling the sample count past the list (up to --max-spp,
default 1024) until FLIP <= F, so that the curve brackets a given FLIP.
Environment: VLF (the vlf binary, default target/release/vlf),
MITSUBA_VENV (the venv to use or install into, default /tmp/mitsuba-venv),
MITSUBA_VARIANT (force a variant), WORK (scratch folder, default /tmp/vlf-mitsuba).
Exit status 2 when mitsuba cannot be installed or run here.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SCENE = "../shared/scenes/paper_a_front.xml"
REF = "../shared/refs/paper_a_front.exr"
VENV = os.environ.get("MITSUBA_VENV", "/tmp/mitsuba-venv")
VPY = os.path.join(VENV, "bin", "python")


def log(msg):
    print("[mitsuba %s] %s" % (time.strftime("%H:%M:%S"), msg), file=sys.stderr, flush=True)


def worker(variant, spp, out, scene):
    """Child process: render once, print the seconds spent in mi.render."""
    import mitsuba as mi

    mi.set_variant(variant)
    s = mi.load_file(scene)
    if variant.startswith("llvm") or variant.startswith("cuda"):
        # JIT warm-up so that the timed render measures rendering, not compilation
        mi.render(s, spp=1)
    t0 = time.perf_counter()
    img = mi.render(s, spp=spp)
    try:
        import drjit as dr
        dr.eval(img)
        dr.sync_thread()
    except Exception:
        pass
    secs = time.perf_counter() - t0
    mi.util.write_bitmap(out, img)
    print("seconds=%.6f" % secs, flush=True)


def ensure_mitsuba():
    """Return True when the venv has mitsuba (installing it if needed)."""
    def has():
        return os.path.exists(VPY) and subprocess.run(
            [VPY, "-c", "import mitsuba"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
    if has():
        return True
    log("installing mitsuba into %s" % VENV)
    try:
        if not os.path.exists(VPY):
            subprocess.check_call([sys.executable, "-m", "venv", VENV])
        subprocess.check_call([VPY, "-m", "pip", "install", "-q", "mitsuba", "numpy"])
    except (subprocess.CalledProcessError, OSError) as e:
        log("install failed: %s" % e)
        return False
    return has()


def render(variant, spp, out, scene=SCENE):
    p = subprocess.run([VPY, os.path.abspath(__file__), "--worker", variant, str(spp), out, scene],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    m = re.search(r"seconds=([\d.]+)", p.stdout)
    if p.returncode != 0 or not m:
        lines = p.stderr.strip().splitlines()
        errs = [l for l in lines if "ERROR" in l or "Error" in l]
        return None, ((errs or lines or ["rc %d" % p.returncode])[0 if errs else -1])[:200]
    return float(m.group(1)), None


def compare(vlf, exr, ref=REF, fidelity=False):
    cmd = [VPY, os.path.join(REPO, "..", "shared", "tools", "fidelity.py"), ref, exr] if fidelity else [vlf, "compare", ref, exr]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    m = re.search(r"rmse=(\S+)\s+relmse=(\S+)\s+flip=(\S+)", p.stdout.strip().splitlines()[-1] if p.stdout.strip() else "")
    return (float(m.group(1)), float(m.group(2)), float(m.group(3))) if m else None


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5])
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", default="4,16,64,128")
    ap.add_argument("--reach", type=float, default=None)
    ap.add_argument("--max-spp", type=int, default=1024)
    ap.add_argument("--json", default=None)
    ap.add_argument("--scene", default=SCENE)
    ap.add_argument("--ref", default=REF)
    ap.add_argument("--fidelity", action="store_true",
                    help="score with ../shared/tools/fidelity.py (in the venv) instead of vlf compare")
    ap.add_argument("--repeats", type=int, default=2,
                    help="renders per sample count; the fastest is kept (the machine is shared)")
    a = ap.parse_args()
    os.chdir(REPO)
    vlf = os.path.abspath(os.environ.get("VLF", os.path.join(REPO, "target", "release", "vlf")))
    work = os.environ.get("WORK", "/tmp/vlf-mitsuba")
    os.makedirs(work, exist_ok=True)
    result = {"scene": a.scene, "reference": a.ref, "ok": False, "points": [],
              "scorer": "fidelity.py" if a.fidelity else "vlf compare"}

    def finish(code):
        if a.json:
            with open(a.json, "w") as f:
                json.dump(result, f, indent=1)
        sys.exit(code)

    if not ensure_mitsuba():
        result["error"] = "mitsuba could not be installed from PyPI into %s" % VENV
        print(result["error"])
        finish(2)
    result["mitsuba_version"] = subprocess.run(
        [VPY, "-c", "import mitsuba; print(mitsuba.__version__)"], stdout=subprocess.PIPE, text=True).stdout.strip()

    variants = [os.environ["MITSUBA_VARIANT"]] if os.environ.get("MITSUBA_VARIANT") else ["llvm_ad_rgb", "scalar_rgb"]
    variant = None
    for v in variants:
        secs, err = render(v, 1, os.path.join(work, "probe_%s.exr" % v), a.scene)
        if secs is not None:
            variant = v
            break
        log("variant %s does not run here: %s" % (v, err))
        result.setdefault("variant_failures", {})[v] = err
    if variant is None:
        result["error"] = "no mitsuba variant ran here"
        print(result["error"])
        finish(2)
    result["variant"] = variant
    log("variant %s (mitsuba %s)" % (variant, result["mitsuba_version"]))

    spps = [int(s) for s in a.spp.split(",")]
    i = 0
    while i < len(spps):
        spp = spps[i]
        out = os.path.join(work, "mitsuba_%s_%s_%dspp.exr" % (
            os.path.splitext(os.path.basename(a.scene))[0], variant, spp))
        times, err = [], None
        for _ in range(max(1, a.repeats)):
            t, err = render(variant, spp, out, a.scene)
            if t is None:
                break
            times.append(t)
        secs = min(times) if times and err is None else None
        if secs is None:
            log("%d spp failed: %s" % (spp, err))
            result.setdefault("failures", {})[str(spp)] = err
        else:
            c = compare(vlf, out, a.ref, a.fidelity)
            pt = {"spp": spp, "seconds": secs, "all_seconds": times}
            if c:
                pt.update({"rmse": c[0], "relmse": c[1], "flip": c[2]})
            result["points"].append(pt)
            log("%5d spp %8.2f s  flip %s" % (spp, secs, "%.4f" % c[2] if c else "n/a"))
            if (i == len(spps) - 1 and a.reach is not None and c and c[2] > a.reach and spp * 2 <= a.max_spp):
                spps.append(spp * 2)
        i += 1
    result["ok"] = bool(result["points"])
    result["repeats"] = a.repeats
    print("variant %s, mitsuba %s, %s, 300x300 (render time only, scene load excluded; fastest of %d)"
          % (variant, result["mitsuba_version"], a.scene, a.repeats))
    print("%6s %10s %8s" % ("spp", "seconds", "FLIP"))
    for p in result["points"]:
        print("%6d %10.2f %8s" % (p["spp"], p["seconds"], "%.4f" % p["flip"] if "flip" in p else "n/a"))
    finish(0 if result["ok"] else 2)


if __name__ == "__main__":
    main()
