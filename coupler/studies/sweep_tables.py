"""The sweeps' tables in docs/validation.md, generated from the committed results of `sphdem bench
accuracy` (benchmarks/results/accuracy/<sweep>/<sweep>.md), so that the docs and the results
cannot drift apart.

A table lives in the docs between the two markers of its results file,

    <!-- bench accuracy: benchmarks/results/accuracy/static_tank_2d/static_tank_2d.md (generated: make docs) -->
    ...
    <!-- end of bench accuracy: benchmarks/results/accuracy/static_tank_2d/static_tank_2d.md -->

and holds that file's text without its title line: the observed order, the reference, and the
table of runs (and other codes' runs where there are).  `refresh` rewrites every such block from
its file (`make docs`); `stale` lists the blocks that differ from their file, which the test
suite asserts is none (tests/test_sweep_tables.py), as it asserts that every committed sweep
result has its block.  The prose around a block (what the figures mean) stays written by hand.
"""
import glob
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RESULTS = os.path.join("benchmarks", "results", "accuracy")
BLOCK = re.compile(r"<!-- bench accuracy: (?P<path>\S+) \(generated: make docs\) -->\n(?P<body>.*?)"
                   r"<!-- end of bench accuracy: (?P=path) -->", re.S)


def begin(path):
    return f"<!-- bench accuracy: {path} (generated: make docs) -->"


def end(path):
    return f"<!-- end of bench accuracy: {path} -->"


def body(path, root=ROOT):
    """The block's text for the results file `path` (relative to root): the file without its
    title line and the blank lines around it."""
    with open(os.path.join(root, path)) as fh:
        lines = fh.read().splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    while lines and not lines[0].strip():
        lines = lines[1:]
    while lines and not lines[-1].strip():
        lines = lines[:-1]
    return "\n".join(lines) + "\n"


def results_files(root=ROOT):
    """Every committed sweep result (relative paths), in name order."""
    return sorted(os.path.relpath(p, root) for p in glob.glob(os.path.join(root, RESULTS, "**", "*.md"), recursive=True)
                  if os.path.basename(p) == os.path.basename(os.path.dirname(p)) + ".md"
                  or os.path.basename(os.path.dirname(p)).startswith("levels_"))


def blocks(text):
    """{results path: block body} of the blocks in a docs text."""
    return {m.group("path"): m.group("body") for m in BLOCK.finditer(text)}


def stale(doc_path, root=ROOT):
    """(paths of blocks whose body differs from their results file, paths of results files with no block)."""
    with open(doc_path) as fh:
        found = blocks(fh.read())
    differ = [p for p, b in found.items() if not os.path.exists(os.path.join(root, p)) or b != body(p, root)]
    missing = [p for p in results_files(root) if p not in found]
    return differ, missing


def refresh(doc_path, root=ROOT):
    """Rewrite every block of doc_path from its results file; returns the paths rewritten.  A block
    whose results file is gone raises FileNotFoundError naming it."""
    with open(doc_path) as fh:
        text = fh.read()
    changed = []

    def sub(m):
        path = m.group("path")
        if not os.path.exists(os.path.join(root, path)):
            raise FileNotFoundError(f"{doc_path}: a sweep table's results file {path} is not there (rerun its sweep or "
                                    "remove the block)")
        new = body(path, root)
        if new != m.group("body"):
            changed.append(path)
        return f"{begin(path)}\n{new}{end(path)}"
    text = BLOCK.sub(sub, text)
    with open(doc_path, "w") as fh:
        fh.write(text)
    return changed


if __name__ == "__main__":
    import sys
    doc = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "docs", "validation.md")
    done = refresh(doc)
    differ, missing = stale(doc)
    print(f"{doc}: {len(done)} sweep table(s) rewritten" + (f"; results with no table: {', '.join(missing)}" if missing else ""))
    sys.exit(1 if missing else 0)
