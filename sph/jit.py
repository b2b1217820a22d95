"""One place for numba compilation flags.

Every compiled function in sphdem is decorated here:

- `kernel`: a small pure function on one pair or one particle (physics terms, kernels);
  inlined (numba IR) into the drivers that call it.
- `driver`: a loop over particles (the only place `prange` appears).  Drivers take the kernel
  shape (and the coupling laws) as function arguments; `specialise` fixes them in a generated
  module file so the composition compiles once per machine and is cached (numba cannot cache a
  function specialised on another function object).  The other SPH terms are run-time choices
  (sph/terms.py, `*_choice`), so one build per kernel shape serves every scene.
- `serial`: a compiled helper without threading (counting sort, small reductions); cached.

The on-disk cache lives in $XDG_CACHE_HOME/sphdem/numba/<key> (~/.cache/...), where <key> hashes
every source file of sph, dem_adapters and coupler: numba re-validates a cached function against
its own file only, so a change to a physics term inlined into a driver in another file would
otherwise leave the driver compiled with the old term.  Any source change (an upgrade, an edit)
therefore compiles afresh; the three newest keys are kept.  NUMBA_CACHE_DIR overrides this.
The key also says whether drivers are built parallel or serial (SPHDEM_SERIAL): numba's cache
index does not record the `parallel` flag, so the two builds of one source would otherwise load
each other's machine code.

Environment switches:
- ``SPHDEM_NO_CACHE=1``  compile afresh (no on-disk cache), e.g. to measure cold start;
- ``SPHDEM_SERIAL=1``    compile drivers without ``parallel=True`` (debugging, profiling).
- ``SPHDEM_NUMBA_PATCH=0`` leave numba's copy propagation as it is (sph/compile_speed.py).

`serial_builds()` does the same for the drivers `specialise` makes inside a `with` block (they
compile ~2.3x faster; tests/test_equivalence.py checks that the parallel build equals the
serial one to the bit).
"""
import contextlib
import os

import numba

from sph import compile_speed

CACHE = os.environ.get("SPHDEM_NO_CACHE", "0") != "1"
PARALLEL = os.environ.get("SPHDEM_SERIAL", "0") != "1"
KEEP_CACHES = 3
_SERIAL_SCOPE = [False]        # inside serial_builds(): specialise builds serial drivers


def user_cache_root():
    """$XDG_CACHE_HOME/sphdem (default ~/.cache/sphdem)."""
    return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
                        "sphdem")


def source_key(top=None):
    """16 hex digits of a hash over every .py file of the packages numba compiles from (under
    `top`, default this checkout)."""
    import glob
    import hashlib
    top = top or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    digest = hashlib.sha256()
    for pkg in ("sph", "dem_adapters", "coupler"):
        for path in sorted(glob.glob(os.path.join(top, pkg, "**", "*.py"), recursive=True)):
            digest.update(os.path.relpath(path, top).encode())
            with open(path, "rb") as fh:
                digest.update(fh.read())
    return digest.hexdigest()[:16]


def _use_keyed_cache():
    """Point numba's cache at user_cache_root()/numba/<source_key()> (before anything compiles);
    prune all but the KEEP_CACHES newest keys.  Left alone without a writable cache directory."""
    import shutil
    base = os.path.join(user_cache_root(), "numba")
    here = os.path.join(base, source_key() + ("" if PARALLEL else "-serial"))
    try:
        os.makedirs(here, exist_ok=True)
        os.utime(here)
    except OSError:
        return
    numba.config.CACHE_DIR = here
    try:
        old = sorted((os.path.join(base, d) for d in os.listdir(base)), key=os.path.getmtime, reverse=True)
        for d in old[KEEP_CACHES:]:
            shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


if CACHE and not os.environ.get("NUMBA_CACHE_DIR"):
    _use_keyed_cache()

# Threading layer: OpenMP first.  numba prefers TBB when a libtbb is installed, and the one
# Debian's LIGGGHTS/YADE packages pull in (libtbb12 2021.8) made every parallel call slower and
# leakier the longer a process ran (measured: a 395-particle loop went from 2 µs to 635 µs per
# call over 8000 calls, +10 MiB per 2000; with OpenMP it stays at 2 µs).  NUMBA_THREADING_LAYER
# still overrides this.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

# numba's parallel compiler with an equivalent, faster copy propagation (sph/compile_speed.py)
compile_speed.install()


def kernel(fn):
    """Compile a pure one-pair / one-particle function, inlined into its callers at numba-IR
    level (measured: an out-of-line call per pair costs ~5x the pair arithmetic)."""
    return numba.njit(cache=CACHE, nogil=True, inline="always")(fn)


def driver(fn):
    """Compile a particle-loop driver (parallel unless SPHDEM_SERIAL=1)."""
    return numba.njit(cache=False, parallel=PARALLEL, nogil=True)(fn)


def cached_driver(fn):
    """Compile a parallel driver that takes no function arguments (cacheable)."""
    return numba.njit(cache=CACHE, parallel=PARALLEL, nogil=True)(fn)


def serial(fn):
    """Compile a serial helper (counting sorts, small reductions)."""
    return numba.njit(cache=CACHE, nogil=True)(fn)


@contextlib.contextmanager
def serial_builds():
    """Within the block, `specialise` returns serial builds (no ``parallel=True``) of its
    drivers, cached apart from the parallel ones.  The same source and terms: only `prange`
    runs as `range`."""
    before = _SERIAL_SCOPE[0]
    _SERIAL_SCOPE[0] = True
    try:
        yield
    finally:
        _SERIAL_SCOPE[0] = before


def specialise(fn, **terms):
    """A cacheable copy of driver `fn` with the physics terms fixed.

    Drivers take their terms (kernel shape, viscosity, ...) as function arguments, which numba
    compiles once per process and cannot cache.  This writes the driver's source once per term
    combination into a module file (user cache directory, $SPHDEM_DRIVER_CACHE or
    ~/.cache/sphdem/drivers) where each term argument is replaced by a module-level import of
    the chosen term, compiles it with cache=True, and returns a callable with the original
    signature (the term arguments are ignored).  The file name hashes the driver's source, the
    term names, the sources of the sph modules the drivers inline and of the driver's and terms'
    own modules, so an edit to any of them
    compiles afresh instead of reusing a stale cache; a serial build (SPHDEM_SERIAL=1,
    serial_builds()) has a file of its own.  With SPHDEM_NO_CACHE=1 the plain driver is
    returned (in serial_builds(), a serial copy of it)."""
    parallel = PARALLEL and not _SERIAL_SCOPE[0]
    if not CACHE:
        return fn if parallel == PARALLEL else numba.njit(parallel=False, nogil=True)(fn.py_func)
    import ast
    import hashlib
    import importlib.util
    import inspect
    import sys
    import tempfile

    py = fn.py_func
    tree = ast.parse(inspect.getsource(py))
    func = tree.body[0]
    func.decorator_list = []
    params = [a.arg for a in func.args.args]
    missing = set(terms) - set(params)
    if missing:
        raise TypeError(f"{py.__name__} has no parameters {sorted(missing)}")
    alias = {name: f"_term_{name}" for name in terms}

    class Rename(ast.NodeTransformer):
        def visit_Name(self, node):
            if node.id in alias:
                return ast.copy_location(ast.Name(id=alias[node.id], ctx=node.ctx), node)
            return node

    func.body = [Rename().visit(stmt) for stmt in func.body]
    for a in func.args.args:
        if a.arg in alias:
            a.arg = f"_unused_{a.arg}"
    imports = [f"from {py.__module__} import *"]
    for name, term in sorted(terms.items()):
        t = term.py_func
        imports.append(f"from {t.__module__} import {t.__name__} as {alias[name]}")
    body = ast.unparse(tree)
    here = os.path.dirname(os.path.abspath(__file__))
    digest = hashlib.sha1(body.encode())
    for mod in ("pair_loops", "terms", "kernels", "cell_list", "jit"):
        with open(os.path.join(here, f"{mod}.py"), "rb") as fh:
            digest.update(fh.read())
    # the driver's own module and the modules of its terms (helpers they inline may live there)
    sources = {inspect.getsourcefile(py)} | {inspect.getsourcefile(t.py_func) for t in terms.values()}
    for src in sorted(sources):
        with open(src, "rb") as fh:
            digest.update(fh.read())
    for line in imports:
        digest.update(line.encode())
    tag = digest.hexdigest()[:16]
    mod_name = f"sphdem_{py.__name__}_{tag}" + ("" if parallel else "_serial")
    root = os.environ.get("SPHDEM_DRIVER_CACHE") or os.path.join(user_cache_root(), "drivers")
    path = os.path.join(root, mod_name + ".py")
    try:
        os.makedirs(root, exist_ok=True)
    except OSError:             # no writable cache directory: compile per process instead
        return fn if parallel == PARALLEL else numba.njit(parallel=False, nogil=True)(fn.py_func)
    if not os.path.exists(path):
        # written once (never rewritten: a new mtime would invalidate numba's cache)
        fd, tmp = tempfile.mkstemp(dir=root, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write("# generated by sph.jit.specialise; safe to delete\n" + "\n".join(imports) + "\n\n\n" + body + "\n")
        os.replace(tmp, path)
    if mod_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        spec.loader.exec_module(module)
    module = sys.modules[mod_name]
    compiled = numba.njit(cache=True, parallel=parallel, nogil=True)(getattr(module, py.__name__))
    unused = [params.index(name) for name in terms]

    def call(*args):
        args = list(args)
        for k in unused:
            args[k] = None
        return compiled(*args)

    call.__doc__ = py.__doc__
    call.__name__ = py.__name__
    return call
