"""Record every numba compile of every Python process (cold-start measurements, docs/validation.md).

    PYTHONPATH=benchmarks/compile_events CREC_LOG=/tmp/compiles.tsv XDG_CACHE_HOME=$(mktemp -d) make test

Each line: pid, end time [s since the epoch], wall [s], CPU [s] of the process, function.  Nested
compiles (a callee compiled inside its caller) appear as their own lines inside the caller's
interval; count the outermost intervals per pid for the total.  Cache loads are not compiles and
do not appear.  Does nothing without CREC_LOG.
"""
import os
import time

_LOG = os.environ.get("CREC_LOG")
if _LOG:
    try:
        from numba.core import event as _event

        class _Recorder(_event.Listener):
            def __init__(self):
                self.started = {}

            def on_start(self, ev):
                self.started[id(ev.data["dispatcher"]), str(ev.data["args"])] = time.perf_counter(), time.process_time()

            def on_end(self, ev):
                disp = ev.data["dispatcher"]
                t0, c0 = self.started.pop((id(disp), str(ev.data["args"])), (time.perf_counter(), time.process_time()))
                fn = getattr(disp, "py_func", None)
                name = f"{fn.__module__}.{fn.__qualname__}" if fn else str(disp)
                with open(_LOG, "a") as fh:
                    fh.write(f"{os.getpid()}\t{time.time():.2f}\t{time.perf_counter() - t0:.3f}\t"
                             f"{time.process_time() - c0:.3f}\t{name}\n")

        _event.register("numba:compile", _Recorder())
    except ImportError:
        pass
