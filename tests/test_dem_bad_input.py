"""Bad DEM input stops with a message naming the key or argument, the value and what is allowed."""
import pytest

from dem_adapters.base import DEMInputError
from dem_adapters.reference.engine import ReferenceDEM


def engine():
    return ReferenceDEM(2, [-0.1, -0.1], [0.1, 0.1], gravity=[0.0, -9.81])


def test_overlapping_start_names_both_particles():
    dem = engine()
    dem.add_particles([[0.0, 0.0], [0.015, 0.0], [0.05, 0.0]], 0.01, 2500, 1e6, 1e6, 0.5)
    with pytest.raises(DEMInputError, match=r"particles 0 and 1 overlap by 0\.5.*allowed: 0\.01"):
        dem.step(1e-6)


@pytest.mark.parametrize("field, kwargs, message", [
    ("radius", dict(radius=0.0), r"radius = 0 .*> 0 m"),
    ("density", dict(density=-1.0), r"density = -1 .*> 0"),
    ("kn", dict(kn=0.0), r"kn = 0 .*> 0 N/m"),
    ("friction", dict(mu=-0.1), r"friction = -0\.1 .*>= 0"),
    ("damping", dict(beta_n=1.0), r"damping_normal = 1 .*0 <= β < 1"),
])
def test_nonphysical_particle_values(field, kwargs, message):
    args = dict(x=[[0.0, 0.0]], radius=0.01, density=2500.0, kn=1e6, ks=1e6, mu=0.5)
    args.update(kwargs)
    with pytest.raises(DEMInputError, match=message):
        engine().add_particles(**args)


def test_dt_above_the_critical_step():
    dem = engine()
    dem.add_particles([[0.0, 0.0]], 0.01, 2500, 1e6, 1e6, 0.5)
    limit = dem.critical_dt()
    with pytest.raises(DEMInputError, match=r"'dem\.dt'.*exceeds the DEM critical step.*'auto'"):
        dem.step(1.5 * limit)
    dem.step(0.5 * limit)       # a stable step is accepted


def test_bond_between_particles_that_do_not_touch():
    dem = engine()
    dem.add_particles([[0.0, 0.0], [0.021, 0.0], [0.042, 0.0]], 0.01, 2500, 1e6, 1e6, 0.5)
    with pytest.raises(DEMInputError, match=r"bond between particles 0 and 1: they do not touch"):
        dem.add_bonds([[0, 1]], 1e9, 1e9, 1e5, 1e5)
