"""One `sphdem run` as a separate process, the way a user starts one (the studies that time runs
use it: accuracy.py, stage_costs.py, benchmarks/run_time_estimate.py)."""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def sphdem_run(scene, out_dir, sets=(), threads=1, label=None, python=sys.executable):
    """Run `scene` (a path) into out_dir (replacing what is there) on `threads` threads, quietly,
    without snapshots or the progress line, with the --set overrides `sets`; return its
    summary.json.  A failed run raises RuntimeError with the run's label and the end of its
    stderr."""
    cmd = [python, "-m", "coupler.cli", "--threads", str(threads), "run", scene, "--quiet", "--overwrite", "--out",
           out_dir, "--set", "output.snapshots=[]", "--set", "output.progress=false"]
    for s in sets:
        cmd += ["--set", s]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        name = label or os.path.splitext(os.path.basename(scene))[0]
        raise RuntimeError(f"{name}: sphdem run exited {done.returncode}:\n{done.stderr[-2000:]}")
    with open(os.path.join(out_dir, "summary.json")) as fh:
        return json.load(fh)
