"""What the repository's measuring scripts (fidelity.py, performance.py) share."""


def error_line(out, rc):
    """The line that says why a command failed: a Rust panic's message, else an error line, else the last."""
    lines = [l for l in out.strip().splitlines() if l.strip()]
    for i, l in enumerate(lines):
        if "panicked at" in l:
            return (l.strip() + " " + (lines[i + 1].strip() if i + 1 < len(lines) else ""))[:300]
    for l in lines:
        if l.lower().startswith("error"):
            return l.strip()[:300]
    return (lines[-1] if lines else "rc %d" % rc)[:300]


def render_references(data, scenes, spp):
    """Renders each `data/SCENE.xml` with Mitsuba 3 (`scalar_rgb`, `spp` samples per pixel) into `data/SCENE_reference.exr`."""
    import os

    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    for scene in scenes:
        loaded = mi.load_file(os.path.join(data, scene + ".xml"))
        image = mi.render(loaded, spp=spp)
        path = os.path.join(data, scene + "_reference.exr")
        # Half floats: a small file, far finer than the noise at any spp.
        mi.Bitmap(image).convert(component_format=mi.Struct.Type.Float16).write(path)
        print(f"wrote {path} ({spp} spp)")
