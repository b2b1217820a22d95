"""The ranks other than 0 of `mpiexec -n N sphdem ...`.

Rank 0 runs the command as in a serial run: it reads the scene, checks it, runs the loop and
writes every file.  When it builds a run (coupler.run.make_run) it sends ("build", scene) and
every rank builds the same run at once (its slab of the fluid, a replica of the DEM); from then on
each collective solver call on rank 0 is run by every rank (sph/distributed.py); ("end",) ends
a run, ("stop", exit code) the command (coupler/cli.py sends it whatever way rank 0 finishes).
A rank that fails stops all ranks (sph.distributed.fail_all), so no rank waits for ever.
"""
import signal

from coupler.scene.schema import SceneError
from sph.distributed import fail_all


def serve_rank(comm):
    """A rank other than 0: build and serve rank 0's runs until it stops; returns its exit code.
    Interrupts are rank 0's to handle (it checkpoints, with every rank's help, at a step's end)."""
    import os

    from coupler.run import make_run
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    while True:
        msg = comm.bcast(None)
        if msg[0] == "stop":
            return msg[1]
        if msg[0] != "build":
            continue
        try:
            run = make_run(msg[1], os.devnull, quiet=True)
        except SceneError:
            continue                   # rank 0 raised it too, and reports it
        except BaseException:
            fail_all(comm, "building the run")
        msg = run.solver.serve()
        if msg[0] == "stop":
            return msg[1]


def stop_ranks(code):
    """Rank 0, whatever way the command ended: the other ranks exit with `code`."""
    from sph.decomposition import started
    comm = started()
    if comm is not None and comm.size > 1 and comm.rank == 0:
        comm.bcast(("stop", code))
