#!/usr/bin/env python3
"""The shape of the code, read from its source: the module import graph of each crate,
the largest source files and the longest functions, test code left out.

    python3 scripts/structure.py            # both crates; exit 1 on any problem
    python3 scripts/structure.py --edges    # also every module's imports

A module is a file (`a/b.rs` or `a/b/mod.rs` is `a::b`). An import is a path naming an
item through `crate::`, `super::`, `self::` or a child module, in a `use` line or in
code; an item named through a module's re-export counts as imported from the module
that defines it, and a module's `pub use` of its own child's item is its façade, not an
import. Problems: a cycle (which includes two modules importing each other), an
import that runs up the library's layers (below: each layer imports only those before
it), a file of over 800 lines or a function of over 100 lines outside tests.
"""
import os
import re
import sys

# The library's layers, bottom first: a module imports only from its own layer or those
# before it.
LAYERS = ["ltl", "checkpoint", "env", "learn", "algo", "run", "eval", "experiment",
          "compose", "cli", ""]
CRATES = [("src", "lpopl", LAYERS), ("python/src", "lpopl_py", None)]
MAX_FILE, MAX_FN = 800, 100


def modules(src):
    mods = {}
    for dp, _, fns in os.walk(src):
        for f in fns:
            if not f.endswith(".rs"):
                continue
            p = os.path.join(dp, f)
            rel = os.path.relpath(p, src)[:-3].split(os.sep)
            if rel[-1] in ("mod", "lib", "main"):
                rel = rel[:-1]
            if "tests" in rel:
                continue
            mods[tuple(rel)] = p
    return mods


def without_tests(text):
    """The lines of `text` outside items marked `#[cfg(test)]`."""
    lines, out, i = text.split("\n"), [], 0
    while i < len(lines):
        if lines[i].strip().startswith("#[cfg(test)]"):
            j, depth, opened = i + 1, 0, False
            while j < len(lines):
                t = strip(lines[j])
                depth += t.count("{") - t.count("}")
                opened = opened or "{" in t
                if (opened and depth <= 0) or (not opened and t.rstrip().endswith(";")):
                    break
                j += 1
            i = j + 1
            continue
        out.append(lines[i])
        i += 1
    return out


def strip(line):
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return line.split("//")[0]


def use_paths(tree):
    """The paths of a use tree: `a::{b, c::{d, e}}` gives a::b, a::c::d, a::c::e."""
    tree = tree.strip()
    m = re.match(r"^([\w:]*?)(::)?\{(.*)\}$", tree, re.S)
    if not m:
        return [[x for x in tree.split(" as ")[0].strip().split("::") if x]]
    head = [x for x in m.group(1).split("::") if x]
    parts, depth, cur = [], 0, ""
    for ch in m.group(3):
        depth += (ch == "{") - (ch == "}")
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    paths = []
    for p in filter(str.strip, parts):
        paths += [head] if p.strip() == "self" else [head + q for q in use_paths(p)]
    return paths


def absolute(mods, m, path, crate):
    """`path` as written in module `m`, from the crate's root (None: not this crate's)."""
    if path[0] in ("crate", crate):
        return path[1:]
    if path[0] == "self":
        return list(m) + path[1:]
    if path[0] == "super":
        base = list(m)
        while path and path[0] == "super":
            base, path = base[:-1], path[1:]
        return base + path
    if tuple(m) + (path[0],) in mods:
        return list(m) + path
    return None


def defining(mods, full):
    for n in range(len(full), -1, -1):
        if tuple(full[:n]) in mods:
            return tuple(full[:n])
    return None


USE = re.compile(r"\b(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);")
PATH = re.compile(r"\b((?:crate|super|self)(?:::\w+)+)")


def graph(src, crate):
    mods = modules(src)
    code = {m: "\n".join(strip(l) for l in without_tests(open(p).read())) for m, p in mods.items()}
    reexports = {}
    for m, text in code.items():
        r = {}
        for u in USE.finditer(text):
            if not u.group(1):
                continue
            for path in use_paths(u.group(2)):
                full = path and absolute(mods, m, path, crate)
                t = full and defining(mods, full)
                if t and t != m:
                    r[path[-1]] = t
        reexports[m] = r
    edges = {}
    for m, text in code.items():
        paths = []
        for u in USE.finditer(text):
            for path in use_paths(u.group(2)):
                facade = u.group(1) and path and (tuple(m) + (path[0],) in mods or path[0] == "self")
                if path and not facade:
                    paths.append(path)
        rest = USE.sub("", text)
        paths += [p.group(1).split("::") for p in PATH.finditer(rest)]
        targets = set()
        for path in paths:
            full = absolute(mods, m, path, crate)
            t = full is not None and defining(mods, full)
            while t and len(full) > len(t) and full[len(t)] in reexports.get(t, {}):
                t = reexports[t][full[len(t)]]
            if t and t != m:
                targets.add(t)
        edges[m] = targets
    return mods, edges


def cycles(edges):
    index, low, stack, on, found = {}, {}, [], set(), []
    sys.setrecursionlimit(10_000)

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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
            if len(comp) > 1:
                found.append(comp)

    for v in list(edges):
        if v not in index:
            visit(v)
    return found


FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)")


def functions(path):
    lines = without_tests(open(path).read())
    found, i = [], 0
    while i < len(lines):
        m = FN.match(lines[i])
        if m:
            depth, opened, j = 0, False, i
            while j < len(lines):
                t = strip(lines[j])
                depth += t.count("{") - t.count("}")
                opened = opened or "{" in t
                if (opened and depth == 0) or (not opened and t.rstrip().endswith(";")):
                    break
                j += 1
            if opened:
                found.append((j - i + 1, f"{path}:{i + 1}", m.group(5)))
        i += 1
    return found


def name(m):
    return "::".join(m) or "(root)"


def main():
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    os.chdir(root)
    problems, files, fns = [], [], []
    for src, crate, layers in CRATES:
        mods, edges = graph(src, crate)
        for comp in cycles(edges):
            problems.append(f"{src}: cycle: " + " -> ".join(name(m) for m in reversed(comp)))
        if layers:
            rank = {l: i for i, l in enumerate(layers)}
            for m, ts in edges.items():
                for t in ts:
                    a, b = (m[:1] or ("",))[0], (t[:1] or ("",))[0]
                    if rank.get(b, -1) > rank.get(a, len(layers)):
                        problems.append(f"{src}: up the layers: {name(m)} -> {name(t)}")
        n = sum(len(t) for t in edges.values())
        print(f"{src}: {len(mods)} modules, {n} imports between them")
        if "--edges" in sys.argv:
            for m in sorted(edges):
                print(f"  {name(m)} -> {', '.join(sorted(name(t) for t in edges[m]))}")
        for p in mods.values():
            if os.path.basename(p) != "tests.rs":
                files.append((len(without_tests(open(p).read())), p))
                fns += functions(p)
    files.sort(reverse=True)
    fns.sort(reverse=True)
    print("largest files (lines outside tests):")
    for n, p in files[:5]:
        print(f"  {n:5} {p}")
    print("longest functions (lines):")
    for n, where, f in fns[:5]:
        print(f"  {n:5} {f} ({where})")
    problems += [f"{p}: {n} lines (over {MAX_FILE})" for n, p in files if n > MAX_FILE]
    problems += [f"{w}: fn {f} is {n} lines (over {MAX_FN})" for n, w, f in fns if n > MAX_FN]
    for p in problems:
        print("problem:", p)
    print(f"{len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
