#!/usr/bin/env python3
"""The crate's top-level modules and what each uses (`crate::NAME` outside
comments and unit tests), as tests/layout.rs reads them, printed as a
Mermaid graph for docs/design.md:

    python3 scripts/module_graph.py > /tmp/graph.md
"""

import os
import re

SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")


def module_of(path):
    first = os.path.relpath(path, SRC).split(os.sep)[0]
    name = first[:-3] if first.endswith(".rs") else first
    return None if name in ("lib", "main", "cli") else name


def uses(code):
    code = code.split("#[cfg(test)]\nmod tests")[0]
    found = set()
    for line in code.splitlines():
        line = line.split("//")[0]
        found.update(re.findall(r"crate::([A-Za-z0-9_]+)", line))
    return found


def graph():
    edges = {}
    for root, _, files in os.walk(SRC):
        for f in files:
            if not f.endswith(".rs") or f == "tests.rs":
                continue
            path = os.path.join(root, f)
            module = module_of(path)
            if module is None:
                continue
            with open(path) as source:
                found = uses(source.read())
            edges.setdefault(module, set()).update(m for m in found if m != module)
    return edges


def main():
    edges = graph()
    print("```mermaid")
    print("graph TD")
    for module in sorted(edges):
        for used in sorted(edges[module]):
            print(f"    {module} --> {used}")
    print("```")


if __name__ == "__main__":
    main()
