"""Kernels against closed forms: normalisation, gradient, support, 2D and 3D."""
import os
import math

import numpy as np
import pytest

from sph.kernels import KERNELS, Kernel
from tests.conftest import ROOT

# numpy >= 2 calls it trapezoid; the project supports numpy >= 1.24 (Debian's, beside YADE)
trapezoid = getattr(np, "trapezoid", None) or np.trapz


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_normalisation(name, dim):
    """∫ W dV = 1: radial quadrature ∫_0^2h W(r) S_d r^(d-1) dr with S_2 = 2π, S_3 = 4π."""
    k = Kernel(name, dim, h=0.37)
    r = np.linspace(0.0, 2 * k.h, 200001)
    shell = 2 * math.pi * r if dim == 2 else 4 * math.pi * r**2
    integral = trapezoid(np.array([k.w(x) for x in r]) * shell, r)
    assert integral == pytest.approx(1.0, abs=1e-8)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_is_derivative(name, dim):
    """dW/dr equals the central finite difference of W (so ∇W = dW/dr r̂ is consistent)."""
    k = Kernel(name, dim, h=0.5)
    for r in np.linspace(0.01, 0.99, 37):
        eps = 1e-6
        fd = (k.w(r + eps) - k.w(r - eps)) / (2 * eps)
        assert k.dwdr(r) == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_wendland_closed_form():
    """Wendland C2 (eq. 41): W = α_d (1 - q/2)^4 (2q + 1), α_2 = 7/(4π h²), α_3 = 21/(16π h³)."""
    h = 0.2
    for q in (0.0, 0.3, 1.0, 1.7, 2.0, 2.5):
        shape = (1 - q / 2) ** 4 * (2 * q + 1) if q < 2 else 0.0
        assert Kernel("wendland_c2", 2, h).w(q * h) == pytest.approx(7 / (4 * math.pi * h**2) * shape)
        assert Kernel("wendland_c2", 3, h).w(q * h) == pytest.approx(21 / (16 * math.pi * h**3) * shape)


def _lattice_sum(name, dim, h_over_dx):
    dx = 0.01
    k = Kernel(name, dim, h_over_dx * dx)
    axes = [np.arange(-7, 8) * dx] * dim
    pts = np.stack(np.meshgrid(*axes), -1).reshape(-1, dim)
    return sum(k.w(np.linalg.norm(p)) for p in pts) * dx**dim


@pytest.mark.parametrize("dim", [2, 3])
def test_wendland_lattice_sum_converges_with_h(dim):
    """Σ_j V_j W_ij on a full square lattice tends to 1 as h/dx grows; at the default h = 1.3 dx
    Wendland C2 over-counts by about 1% (measured 1.0105 in 2D, 1.0095 in 3D) — the same
    lattice error that shows in Morris' viscous operator (docs/validation.md)."""
    errs = [abs(_lattice_sum("wendland_c2", dim, r) - 1) for r in (1.3, 1.6, 2.0, 2.5)]
    assert errs == sorted(errs, reverse=True)
    assert 0.008 < errs[0] < 0.011
    assert errs[-1] < 5e-4


def test_the_compile_cache_is_keyed_by_every_source_file(tmp_path):
    """numba checks a cached driver against its own file only; sph.jit keys the whole cache by a
    hash of all sources, so editing a term in another file (dem_adapters/reference/terms.py,
    inlined into loops.py's drivers) selects a fresh cache instead of the stale driver."""
    import shutil

    import numba

    from sph import jit
    assert numba.config.CACHE_DIR.endswith(jit.source_key()) or not jit.CACHE
    for pkg in ("sph", "dem_adapters", "coupler"):
        shutil.copytree(os.path.join(ROOT, pkg), tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    before = jit.source_key(str(tmp_path))
    assert before == jit.source_key(ROOT)
    terms = tmp_path / "dem_adapters" / "reference" / "terms.py"
    terms.write_text(terms.read_text() + "\n# an edit\n")
    assert jit.source_key(str(tmp_path)) != before
