#!/usr/bin/env python3
"""The layout rules of src/, checked: a file at most 900 lines, a function at most 120 lines,
no `too_many_arguments` allowance, no two modules importing each other, and no module
importing one from a layer above it (the layer order is LAYERS below, lowest first).

    python3 scripts/layout_check.py          # prints every breach, exits 1 if any

Imports are read from the code with comments and string literals removed: `crate::a::b`
paths anywhere, and `super::` paths resolved against the file's own module. A module is a
file (src/a/b.rs is a::b; src/a/mod.rs is a). Two modules "import each other" when each
names the other or something inside it; a parent naming its own children (mod.rs
re-exports) and a child naming its ancestors are the tree itself, not a cycle.
"""
import pathlib
import re
import sys

# Lowest first. A module may import from its own layer and the layers before it.
LAYERS = [
    "action", "geometry", "fsutil", "sensors", "preprocess", "checked",
    "learn", "nav", "safety", "sim", "scip", "camera", "method", "ros", "bag",
    "experiment", "bench",
]
MAX_FILE_LINES = 900
MAX_FN_LINES = 120

SRC = pathlib.Path(__file__).resolve().parent.parent / "src"


def strip(code: str) -> str:
    """Code with comments, string and char literals blanked (newlines kept)."""
    out, i, n = [], 0, len(code)
    while i < n:
        c = code[i]
        if code.startswith("//", i):
            j = code.find("\n", i)
            i = n if j < 0 else j
        elif code.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if code.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif code.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    out.append("\n" if code[i] == "\n" else " ")
                    i += 1
        elif c == "r" and re.match(r'r#*"', code[i:i + 10]) and not (i and (code[i - 1].isalnum() or code[i - 1] == "_")):
            m = re.match(r'r(#*)"', code[i:])
            end = code.find('"' + m.group(1), i + len(m.group(0)))
            end = n if end < 0 else end + 1 + len(m.group(1))
            out.append(re.sub(r"[^\n]", " ", code[i:end]))
            i = end
        elif c == '"':
            j = i + 1
            while j < n and code[j] != '"':
                j += 2 if code[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", code[i:j + 1]))
            i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'|'\\u\{[0-9a-fA-F]+\}'|'\\x..'", code[i:i + 12]):
            m = re.match(r"'(\\.|[^\\'])'|'\\u\{[0-9a-fA-F]+\}'|'\\x..'", code[i:])
            out.append(" " * len(m.group(0)))
            i += len(m.group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def module_of(path: pathlib.Path) -> list:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "mod":
        parts = parts[:-1]
    return parts


def functions(code: str):
    """(name, first line, line count) of every fn with a body."""
    for m in re.finditer(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)", code):
        i, depth = m.end(), 0
        # The body's brace: the first `{` outside parentheses/angle brackets before a `;`.
        while i < len(code) and code[i] not in "{;":
            i += 1
        if i >= len(code) or code[i] == ";":
            continue
        start = code.count("\n", 0, m.start()) + 1
        j = i
        while j < len(code):
            if code[j] == "{":
                depth += 1
            elif code[j] == "}":
                depth -= 1
                if depth == 0:
                    break
            j += 1
        end = code.count("\n", 0, j) + 1
        yield m.group(1), start, end - start + 1


def imports(code: str, me: list) -> set:
    """Module paths (as tuples) that `code`, in module `me`, names."""
    found = set()
    for m in re.finditer(r"\bcrate((?:::[a-z_][a-z0-9_]*)+)", code):
        found.add(tuple(m.group(1).split("::")[1:]))
    for m in re.finditer(r"\b((?:super::)+)((?:[a-z_][a-z0-9_]*::?)*)", code):
        ups = m.group(1).count("super")
        base = me[: len(me) - ups] if ups <= len(me) else []
        rest = [p for p in m.group(2).split("::") if p]
        found.add(tuple(base + rest))
    # `use super::{a, b}` and `use crate::x::{a, b}` groups name each a.
    for m in re.finditer(r"\b(crate|(?:super::)*super)((?:::[a-z_][a-z0-9_]*)*)::\{([^}]*)\}", code):
        if m.group(1) == "crate":
            base = m.group(2).split("::")[1:]
        else:
            ups = m.group(1).count("super")
            base = me[: len(me) - ups] + [p for p in m.group(2).split("::") if p]
        for item in m.group(3).split(","):
            item = item.strip().split("::")[0].strip()
            if re.fullmatch(r"[a-z_][a-z0-9_]*", item) and item != "self":
                found.add(tuple(base + [item]))
    return found


def main() -> int:
    files = sorted(SRC.rglob("*.rs"))
    modules = {tuple(module_of(f)): f for f in files if f.parent.name != "bin" and f.name != "main.rs"}
    breaches = []
    edges = {}
    for f in files:
        text = f.read_text()
        code = strip(text)
        lines = text.count("\n")
        rel = f.relative_to(SRC.parent)
        if lines > MAX_FILE_LINES:
            breaches.append(f"{rel}: {lines} lines (max {MAX_FILE_LINES})")
        for name, start, length in functions(code):
            if length > MAX_FN_LINES:
                breaches.append(f"{rel}:{start}: fn {name} is {length} lines (max {MAX_FN_LINES})")
        if "too_many_arguments" in code:
            breaches.append(f"{rel}: allows clippy::too_many_arguments")
        if f.parent.name == "bin" or f.name == "main.rs":
            continue
        me = module_of(f)
        targets = set()
        for path in imports(code, me):
            # The longest known module prefix of the path.
            for k in range(len(path), 0, -1):
                if path[:k] in modules:
                    targets.add(path[:k])
                    break
        edges[tuple(me)] = targets
        top = me[0] if me else None
        for t in targets:
            if top in LAYERS and t[0] in LAYERS and LAYERS.index(t[0]) > LAYERS.index(top):
                breaches.append(f"{rel}: layer {top} imports {'::'.join(t)} from the layer above ({t[0]})")
    for a, ts in edges.items():
        for b in ts:
            if a < b and a in edges.get(b, ()):
                # Ancestors and descendants are the module tree, not a cycle.
                if a[: len(b)] == b or b[: len(a)] == a:
                    continue
                breaches.append(f"{'::'.join(a)} and {'::'.join(b)} import each other")
    for b in breaches:
        print(b)
    print(f"layout_check: {len(files)} files, {len(breaches)} breaches")
    return 1 if breaches else 0


if __name__ == "__main__":
    sys.exit(main())
