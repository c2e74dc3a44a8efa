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
