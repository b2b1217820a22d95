"""A faster, equivalent copy propagation for numba's parallel compiler (cold start).

numba's `ir_utils.copy_propagate` solves its data-flow equations by fixed-point iteration and
compares successive iterates through `copy.deepcopy` of a dict {block label: set of (lhs, rhs)}
where lhs and rhs are variable names (str).  Deep-copying that structure is a plain copy of
each set (strings and tuples of strings are immutable), but costs a full recursive walk each
iteration: in the `prange` drivers, whose loop bodies hold every inlined physics term, it was
the largest single item of a parallel compile (measured with cProfile on the FPSI case's drivers:
23% of the compile time; the whole compile of that case's functions 12% faster with this).

`install()` replaces it, in `numba.core.ir_utils` and in `numba.parfors.parfor` (which imported
it by name), with the same iteration taking `{label: set(copies)}` snapshots.  The results are
the same objects of the same values, so the compiled code is unchanged
(tests/test_compile_speed.py runs both on every call of a real parallel compile and compares).
It is installed only when numba's function is the one this was written against (its source has
the two deep copies); otherwise numba is left as it is.  SPHDEM_NUMBA_PATCH=0 turns it off.
"""
import inspect
import os

_ORIGINAL = None


def copy_propagate(blocks, typemap):
    """numba.core.ir_utils.copy_propagate with set snapshots instead of deep copies: in_b =
    ∩ out_p over the predecessors p of block b, out_b = gen_b ∪ (in_b − kill_b), iterated to the
    fixed point.  Returns (in_copies, out_copies) as numba's does."""
    from numba.core import ir_utils
    cfg = ir_utils.compute_cfg_from_blocks(blocks)
    entry = cfg.entry_point()
    gen_copies, _all, kill_copies, in_copies, out_copies = ir_utils.init_copy_propagate_data(blocks, entry, typemap)
    old_point = None
    new_point = {label: set(c) for label, c in out_copies.items()}
    while old_point != new_point:
        for label in blocks.keys():
            if label == entry:
                continue
            predecs = [i for i, _d in cfg.predecessors(label)]
            in_copies[label] = out_copies[predecs[0]].copy()
            for p in predecs:
                in_copies[label] &= out_copies[p]
            out_copies[label] = gen_copies[label] | (in_copies[label] - kill_copies[label])
        old_point = new_point
        new_point = {label: set(c) for label, c in out_copies.items()}
    return in_copies, out_copies


def original():
    """numba's own copy_propagate (before install())."""
    from numba.core import ir_utils
    return _ORIGINAL or ir_utils.copy_propagate


def install():
    """Put copy_propagate in place of numba's if numba's is the expected one; returns whether it did."""
    global _ORIGINAL
    if os.environ.get("SPHDEM_NUMBA_PATCH", "1") == "0":
        return False
    try:
        from numba.core import ir_utils
        from numba.parfors import parfor
    except ImportError:
        return False
    if _ORIGINAL is not None:
        return True
    fn = ir_utils.copy_propagate
    try:
        src = inspect.getsource(fn)
    except (OSError, TypeError):
        return False
    if src.count("copy.deepcopy(out_copies)") != 2 or getattr(parfor, "copy_propagate", None) is not fn:
        return False
    _ORIGINAL = fn
    ir_utils.copy_propagate = copy_propagate
    parfor.copy_propagate = copy_propagate
    return True
