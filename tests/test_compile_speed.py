"""sph/compile_speed.py: the faster copy propagation gives numba's own results on every call of a
real parallel compile, and it is installed wherever numba has the function it replaces."""
import numba
import numpy as np
import pytest
from numba.core import ir_utils
from numba.parfors import parfor

from sph import compile_speed


def test_installed_where_numba_has_the_deep_copies():
    """Installed when numba's copy_propagate is the one it replaces (numba 0.68.1 here);
    a numba that changed it is left alone."""
    import inspect
    if inspect.getsource(compile_speed.original()).count("copy.deepcopy(out_copies)") != 2:
        pytest.skip(f"numba {numba.__version__} changed copy_propagate: left as it is")
    assert compile_speed.install()
    assert ir_utils.copy_propagate is compile_speed.copy_propagate
    assert parfor.copy_propagate is compile_speed.copy_propagate


def test_same_copies_as_numba_on_every_call_of_a_parallel_compile(monkeypatch):
    """Both versions on the same blocks at each call while numba compiles a prange loop with
    branches, an inner loop and a reduction (the shape of the pair drivers): equal in- and
    out-sets every time; and the compiled loop gives the plain Python result."""
    ours, theirs = compile_speed.copy_propagate, compile_speed.original()
    calls = []

    def both(blocks, typemap):
        a, b = theirs(blocks, typemap), ours(blocks, typemap)
        calls.append(a == b)
        return b

    monkeypatch.setattr(ir_utils, "copy_propagate", both)
    monkeypatch.setattr(parfor, "copy_propagate", both)

    def loop(x, out):
        total = 0.0
        for i in numba.prange(x.shape[0]):
            acc = 0.0
            for j in range(x.shape[0]):
                d = x[i] - x[j]
                if d * d < 0.25:
                    acc += d if d > 0.0 else -0.5 * d
                elif j % 3 == 0:
                    acc -= 1.0
            out[i] = acc
            total += acc
        return total

    x = np.linspace(0.0, 2.0, 41)
    out, expect = np.zeros_like(x), np.zeros_like(x)
    got = numba.njit(parallel=True, cache=False)(loop)(x, out)
    want = loop(x, expect)               # plain Python: prange is range
    assert len(calls) >= 1 and all(calls), calls
    np.testing.assert_allclose(out, expect, rtol=1e-14, atol=0)
    assert abs(got - want) <= 1e-12 * max(1.0, abs(want))
