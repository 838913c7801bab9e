#!/usr/bin/env python3
"""Keeps the layers of src/ honest: every `crate::X` / `dgui::X` reference from a file in
top-level folder A to folder X must go down the stack (or sideways within one layer), and
the folders must not form a cycle. Prints each violation as file:line and exits 1.

The lowest layer also holds workspace crates the app re-exports under a module name
(`pub use dgui_interface as interface;`): nothing in src/ may bring the folder back, and
the crate itself may reach none of the app (its sources name no `dgui::`, its Cargo.toml
lists only the dependencies below) so that the fuzz targets can build it without OpenCV.

The stack, lowest first (design.md §10; lib.rs says the same):
"""
import os
import re
import sys

LAYERS = [
    ["interface", "sys"],
    ["robot", "gaze", "vision", "render", "confirm", "feedback", "events"],
    ["config"],
    ["contract"],
    ["exec"],
    ["appliance"],
    ["sim", "bench", "print"],
    ["cli"],
]
LEVEL = {name: i for i, layer in enumerate(LAYERS) for name in layer}

# Module name in src/ -> (crate folder beside src/, the dependencies it may have).
CRATES = {
    "interface": ("interface", {"dgui-rt", "nalgebra", "toml", "serde", "strsim"}),
}
APP_REF = re.compile(r"\bdgui::(\w+)")
REF = re.compile(r"\b(?:crate|dgui)::(\w+)")


def strip_comments(line):
    # References in comments and doc comments are prose, not imports.
    i = line.find("//")
    return line if i < 0 else line[:i]


GROUP = re.compile(r"\b(?:crate|dgui)::\{")


def references(text):
    """(line, top-level module) for every path into the crate, grouped `use crate::{a, b::c}`
    included (even when the group spans lines)."""
    line_of = lambda off: text.count("\n", 0, off) + 1
    for m in REF.finditer(text):
        yield line_of(m.start()), m.group(1)
    for m in GROUP.finditer(text):
        depth, i, item_start = 1, m.end(), m.end()
        while i < len(text) and depth:
            c = text[i]
            if c == "{":
                depth += 1
            elif c == "}":
                depth -= 1
            if depth == 1 and c == "," or depth == 0:
                name = re.match(r"\s*(\w+)", text[item_start:i])
                if name:
                    yield line_of(item_start + name.start(1)), name.group(1)
                item_start = i + 1
            i += 1


def scan(root):
    edges = {}  # (from, to) -> first (file, line)
    problems = []
    for dirpath, _, files in os.walk(root):
        for f in sorted(files):
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dirpath, f)
            rel = os.path.relpath(path, root)
            top = rel.split(os.sep)[0]
            top = top[:-3] if top.endswith(".rs") else top
            if top in ("lib", "main"):
                continue
            if top in CRATES:
                problems.append(
                    f"{path}:1: '{top}' is the crate {CRATES[top][0]}/ (re-exported in lib.rs), "
                    "not a folder of src/: move the file there"
                )
                continue
            if top not in LEVEL:
                problems.append(f"{path}:1: folder '{top}' is in no layer (add it to tools/check-layers.py and lib.rs)")
                continue
            with open(path, encoding="utf-8") as fh:
                text = "\n".join(strip_comments(l) for l in fh.read().split("\n"))
            for n, to in references(text):
                if to == top or to not in LEVEL:
                    continue
                edges.setdefault((top, to), (path, n))
                if LEVEL[to] > LEVEL[top]:
                    problems.append(
                        f"{path}:{n}: '{top}' (layer {LEVEL[top] + 1}) imports '{to}' "
                        f"(layer {LEVEL[to] + 1}), which is above it"
                    )
    return edges, problems


def scan_crate(src_root, name):
    """Problems in a re-exported crate: a path into the app, or a dependency it may not have."""
    folder, allowed = CRATES[name]
    crate = os.path.relpath(os.path.join(os.path.dirname(os.path.abspath(src_root)), folder))
    problems = []
    if not os.path.isdir(crate):
        return [f"{crate}: the crate behind '{name}' is missing"]
    for dirpath, _, files in os.walk(os.path.join(crate, "src")):
        for f in sorted(files):
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dirpath, f)
            with open(path, encoding="utf-8") as fh:
                lines = [strip_comments(l) for l in fh.read().split("\n")]
            for n, line in enumerate(lines, 1):
                for m in APP_REF.finditer(line):
                    problems.append(
                        f"{path}:{n}: the {folder} crate (layer 1) reaches into the app "
                        f"('dgui::{m.group(1)}'), which is above it"
                    )
    manifest = os.path.join(crate, "Cargo.toml")
    section = None
    with open(manifest, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            line = line.split("#", 1)[0].strip()
            head = re.match(r"\[([^\]]+)\]$", line)
            if head:
                section = head.group(1)
                continue
            dep = re.match(r"([A-Za-z0-9_-]+)\s*=", line)
            if section == "dependencies" and dep and dep.group(1) not in allowed:
                problems.append(
                    f"{manifest}:{n}: dependency '{dep.group(1)}': the {folder} crate sits below "
                    f"the app and must build without it (allowed: {', '.join(sorted(allowed))})"
                )
    return problems


def cycles(edges):
    graph = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    found, seen = [], set()

    def walk(node, stack):
        for nxt in sorted(graph.get(node, ())):
            if nxt in stack:
                cyc = stack[stack.index(nxt):] + [nxt]
                key = frozenset(cyc)
                if key not in seen:
                    seen.add(key)
                    found.append(cyc)
            elif len(stack) < len(LEVEL):
                walk(nxt, stack + [nxt])

    for start in sorted(graph):
        walk(start, [start])
    return found


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "src"
    edges, problems = scan(root)
    for name in CRATES:
        problems.extend(scan_crate(root, name))
    for cyc in cycles(edges):
        hops = []
        for a, b in zip(cyc, cyc[1:]):
            path, n = edges[(a, b)]
            hops.append(f"{a} -> {b} at {path}:{n}")
        problems.append("cycle between folders: " + "; ".join(hops))
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"layers: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print(f"layers: ok ({len(edges)} folder-to-folder dependencies, all downward, no cycles)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
