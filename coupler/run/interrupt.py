"""SIGINT / SIGTERM: a run stops at the end of the step it is in, writes a checkpoint and its summary
(status "interrupted") and the command line prints how to resume; never a traceback from inside
compiled code, never a silent death.

`catching()` installs the handlers (the command line does, around a command); the drivers' loops
ask `pending()` once per step and call `stop(run)` when it is set.
"""
import contextlib
import signal

_pending = []


class Interrupted(Exception):
    """The run stopped on a signal; `signal_name`, `checkpoint` (path of the checkpoint written)."""

    def __init__(self, signal_name, checkpoint, t):
        super().__init__(f"interrupted by {signal_name} at t = {t:.6g} s")
        self.signal_name, self.checkpoint, self.t = signal_name, checkpoint, t


def _handler(signum, _frame):
    _pending.append(signal.Signals(signum).name)


def pending():
    """The name of the first signal received since `catching()` began, or None."""
    return _pending[0] if _pending else None


@contextlib.contextmanager
def catching():
    """SIGINT and SIGTERM set `pending()` instead of raising or killing the process."""
    old = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    _pending.clear()
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _pending.clear()


def stop(run):
    """End an interrupted run: what the parts hold unwritten (the bond breaks since the last DEM
    check), a checkpoint at the current step, the summary with status 'interrupted', then
    Interrupted (the command line prints the resume command)."""
    for p in run.parts:
        p.on_interrupt()
    path = run.write_checkpoint()
    run.write_summary("interrupted")
    raise Interrupted(pending(), path, run.t if hasattr(run, "t") else run.solver.t)
