"""A run built from parts: `make_run(scene, out_dir).execute()`.

A fluid-only scene is the loop with a FluidPart; a DEM-only scene with a DEMPart; a coupled scene
with FluidPart + DEMPart + CouplingPart; a scene with fluid probes adds a ProbesPart.  The loop
(loop.py), the progress line, the failure handling and the summary exist once; each part
(fluid_part.py, dem_part.py, coupling_part.py, probes_part.py) owns its state, checkpoint,
outputs, checks and timers; the stepper (steppers.py) says how the clock advances.
"""
import copy
import time

import numpy as np

from sph.decomposition import launched_ranks  # noqa: F401  (the launcher's rank count, no MPI import)

DEM_CHECK_EVERY = 20        # SPH steps between DEM stability checks in a coupled run


def refuse_distributed(scene, environ=None):
    """A run started on several MPI ranks decomposes the fluid (sph/distributed.py) and, in a
    coupled scene, replicates the reference DEM on every rank (coupler/coupling/distributed.py);
    any other scene stops before anything is built, naming what cannot be distributed yet:
    DEM-only scenes (the engines' `supports_mpi`, read from the registry) and other engines in a
    coupled scene."""
    from coupler.scene.load import scene_kind
    from coupler.scene.schema import SceneError
    from dem_adapters import registry
    ranks, var = launched_ranks(environ)
    if ranks == 1:
        return
    kind = scene_kind(scene)
    parts = []
    if kind == "dem":
        engine = scene["dem"]["engine"]
        can = sorted(n for n, caps in registry.capabilities().items() if caps.supports_mpi)
        parts.append(f"a DEM-only scene runs in one process; dem.engine '{engine}' has supports_mpi: "
                     f"{str(registry.get(engine).capabilities.supports_mpi).lower()}"
                     f" (engines with it: {', '.join(can) or 'none yet'})")
    elif kind == "coupled" and scene["dem"]["engine"] != "reference":
        parts.append(f"a coupled run replicates the reference DEM on every rank; dem.engine "
                     f"'{scene['dem']['engine']}' is not replicated (use dem.engine: reference)")
    if parts:
        raise SceneError(f"this run was started on {ranks} MPI ranks ({var}={ranks}); sphdem distributes fluid-only "
                         f"scenes, and coupled scenes on the reference DEM, across ranks, but here {'; '.join(parts)}. Run it without mpiexec (use --threads "
                         "for the cores of one machine); docs/architecture.md, 'MPI'.")


def with_dem_walls(scene):
    """The scene with the DEM walls generated from the SPH walls (dem.walls_from_sph) written
    out, so the resolved scene saved with the run holds them and a resume does not add them
    twice."""
    from coupler.scene.dem import walls_from_sph
    if not scene["dem"]["walls_from_sph"]:
        return scene
    scene = copy.deepcopy(scene)
    scene["dem_walls"] = list(scene["dem_walls"]) + walls_from_sph(scene)
    scene["dem"]["walls_from_sph"] = False
    return scene


def structure_walls(scene, dem, n_walls):
    """([the structure particles as an external SPH boundary block], its block index), or ([], None)
    when the scene has no structure."""
    from coupler.coupling.step import structure_volume
    from dem_adapters.base import STRUCTURE
    from sph.solver import WallBlock
    if not scene["dem_structures"]:
        return [], None
    st = dem.start_state
    order = np.argsort(st.id)
    sel = order[st.kind[order] == STRUCTURE]
    r = st.radius[sel]
    block = WallBlock("dem_structures", st.x[sel].copy(), [], {"type": "fixed"}, external=True,
                      volumes=structure_volume(scene["dim"], r),
                      inside_radius=scene["coupling"]["structure_inside_radius"] * r)
    return [block], n_walls


def make_run(scene, out_dir, quiet=False):
    """The run a scene needs (DEM-only scenes never touch the SPH solver).  Under mpiexec every
    rank builds the same run at once (rank 0 tells the others to, coupler/run/distributed.py):
    the collective calls made while building (the first evaluation, the coupling's start) are
    made by every rank in the same order; afterwards only rank 0 drives the run."""
    from sph.decomposition import world
    refuse_distributed(scene)
    comm = world()
    if comm is None:
        return _compose(scene, out_dir, quiet, None)
    if comm.rank == 0:
        comm.bcast(("build", scene))
    comm.inside = True
    try:
        return _compose(scene, out_dir, quiet, comm)
    finally:
        comm.inside = False


def _compose(scene, out_dir, quiet, comm):
    from coupler import reports
    from coupler.run.loop import RunLoop
    from coupler.run.steppers import DEMStepper, SPHStepper
    from coupler.scene.load import build_fluid_problem, scene_kind
    kind = scene_kind(scene)
    tic = time.perf_counter()
    if kind == "fluid":
        from coupler.run.fluid_part import FluidPart
        fluid = FluidPart(scene, build_fluid_problem(scene), comm=comm)
        parts, stepper = [fluid], SPHStepper(fluid)
    elif kind == "dem":
        from coupler.run.dem_part import DEMPart
        dem = DEMPart(scene)
        parts, stepper = [dem], DEMStepper(dem)
    else:
        from coupler.run.coupling_part import CouplingPart
        from coupler.run.dem_part import DEMPart
        from coupler.run.fluid_part import FluidPart
        from coupler.scene.derived import coupling_h
        scene = with_dem_walls(scene)
        dem = DEMPart(scene, check_every=DEM_CHECK_EVERY)
        problem = build_fluid_problem(scene)
        extra, block = structure_walls(scene, dem, len(problem[4]))
        # a distributed fluid's halo holds every fluid particle within the coupling's support
        # of a solid in the slab (coupler/coupling/distributed.py)
        fluid = FluidPart(scene, problem, extra, front_series=False, comm=comm, halo_width=2.0 * coupling_h(scene))
        coupling = CouplingPart(scene, fluid, dem, block)
        parts, stepper = [fluid, dem, coupling], SPHStepper(fluid, coupling, dem)
    if scene["probes"]:
        from coupler.run.probes_part import ProbesPart
        parts.append(ProbesPart(scene, fluid))
    return RunLoop(scene, out_dir, parts, stepper, reports, quiet=quiet, setup_seconds=time.perf_counter() - tic)
