"""coupler/ in layers (coupler/__init__.py, docs/architecture.md): a module imports only from its
own layer or the layers below, and no chain of imports (module-level or inside functions) leads
back to where it started.  The two registries (coupler/reports, dem_adapters/registry) are read
from any layer: they import nothing of the layers above."""
import ast
import glob
import os

from conftest import ROOT

LAYERS = {"coupling": 0, "scene": 1, "reports": 2, "run": 3, "studies": 4, "cli": 5}


def _module_name(path):
    rel = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
    return rel[:-len(".__init__")] if rel.endswith(".__init__") else rel


def _modules():
    return {_module_name(p): p for p in glob.glob(os.path.join(ROOT, "coupler", "**", "*.py"), recursive=True)}


def _imports(path, known):
    """Modules of coupler that `path` imports (a `from pkg import sub` counts as pkg.sub)."""
    out = set()
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("coupler"):
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(sub if sub in known else node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("coupler"))
    return out


def _layer(mod):
    parts = mod.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def test_every_import_goes_down_the_layers():
    known = _modules()
    wrong = []
    for mod, path in known.items():
        for dep in _imports(path, known):
            if dep == "coupler.reports":          # the report registry: names only, imports nothing above
                continue
            a, b = _layer(mod), _layer(dep)
            if a is not None and b is not None and b > a:
                wrong.append(f"{mod} -> {dep}")
    assert not wrong, wrong


def test_the_registries_import_nothing_above_them():
    known = _modules()
    assert _imports(known["coupler.reports"], known) == set()
    reg = os.path.join(ROOT, "dem_adapters", "registry.py")
    assert not any(isinstance(n, (ast.Import, ast.ImportFrom)) and "coupler" in ast.unparse(n)
                   for n in ast.walk(ast.parse(open(reg).read())))


def test_no_import_circles():
    known = _modules()
    graph = {m: {d for d in _imports(p, known) if d in known and d != m} for m, p in known.items()}
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = "open"
        for d in graph[m]:
            if state.get(d) == "open":
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = "done"

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


def _importers_of(package):
    """Source files of sph/, coupler/ and dem_adapters/ that import `package` (anywhere in them)."""
    found = set()
    for path in glob.glob(os.path.join(ROOT, "*", "**", "*.py"), recursive=True):
        rel = os.path.relpath(path, ROOT)
        if rel.split(os.sep)[0] not in ("sph", "coupler", "dem_adapters"):
            continue
        for node in ast.walk(ast.parse(open(path).read())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n == package or n.startswith(package + ".") for n in names):
                found.add(rel)
    return found


def test_mpi_and_hdf5_are_imported_at_the_edges_only():
    """DESIGN.md §9: only the decomposition module and the adapters import mpi4py; only the
    output module imports h5py."""
    assert {p for p in _importers_of("mpi4py") if not p.startswith("dem_adapters")} == {"sph/decomposition.py"}
    assert _importers_of("h5py") == {"sph/output.py"}
