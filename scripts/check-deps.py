#!/usr/bin/env python3
"""No import cycles between the modules of each crate (issue #17).

Cargo already refuses cycles between crates; inside a crate nothing does. This reads every
`crates/*/src/**/*.rs`, takes each `crate::NAME` path outside comments and outside the unit-test
module (`#[cfg(test)] mod tests`) as an edge from the file's top-level module to NAME (`crate::Item` and `crate::{…}`: to the
crate root, whose own code depends on every module it names), and looks
for strongly connected components of more than one module (Tarjan). Prints each crate's module
graph in topological order (leaves first) and exits 1 naming every cycle it finds.

    python3 scripts/check-deps.py          # plain Python 3, no packages
"""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PATH = re.compile(r"\bcrate::([A-Za-z_{][A-Za-z0-9_]*)")
ROOT_MODULE = "(crate root)"


def code_lines(text):
    """The lines of `text` outside comments and the unit-test module."""
    out = []
    lines = text.split("\n")
    for k, line in enumerate(lines):
        s = line.strip()
        if s == "#[cfg(test)]" and k + 1 < len(lines) and lines[k + 1].strip().startswith("mod tests"):
            break
        if s.startswith("//"):
            continue
        out.append(line.split("//")[0] if "//" in line and '"' not in line else line)
    return out


def module_of(src, path):
    rel = path.relative_to(src)
    if len(rel.parts) > 1:
        return rel.parts[0]
    if rel.stem in ("lib", "main"):
        return ROOT_MODULE
    return rel.stem


def graph(src):
    edges = {}
    for path in sorted(src.rglob("*.rs")):
        m = module_of(src, path)
        deps = edges.setdefault(m, set())
        text = path.read_text()
        if m == ROOT_MODULE:
            # The root's own code (beyond `mod`/`pub use` lines) depends on what it names.
            for line in code_lines(text):
                for d in re.findall(r"\b([a-z_][a-z0-9_]*)::", line):
                    deps.add(d)
            continue
        for line in code_lines(text):
            for d in PATH.findall(line):
                # `crate::Item` or `crate::{…}`: an item of the crate root.
                d = d if d[0].islower() else ROOT_MODULE
                if d != m:
                    deps.add(d)
    for m in list(edges):
        edges[m] = {d for d in edges[m] if d in edges and d != m}
    return edges


def cycles(edges):
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out  # Tarjan emits components in reverse topological order: leaves first


def main():
    bad = []
    for src in sorted(ROOT.glob("crates/*/src")):
        edges = graph(src)
        comps = cycles(edges)
        crate = src.parent.name
        print(f"{crate}:")
        for comp in comps:
            deps = sorted(set().union(*(edges[m] for m in comp)) - set(comp))
            name = " ⇄ ".join(comp)
            print(f"  {name} → {', '.join(deps) if deps else '(leaf)'}")
            if len(comp) > 1:
                bad.append(f"{crate}: {name}")
    if bad:
        print("import cycles:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1
    print("no import cycles between modules")
    return 0


if __name__ == "__main__":
    sys.exit(main())
