"""sphdem's coupler, in layers (docs/architecture.md):

    cli.py          the command line (top)
    studies/        many runs of one scene: ensemble, stress
    run/            one run: the loop, its parts (fluid, DEM, coupling), steppers, records
    reports/        figures and error measures written after a run (the report registry)
    coupling/       the fluid-DEM exchange physics: interpolation, force laws, the coupling step
    scene/          the scene: schema, loading, derived values, DEM section, size budget

A layer imports only from the layers below it (and from sph/, dem_adapters/).
"""

VERSION = "0.1.0"
