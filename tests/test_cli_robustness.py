"""The command line under bad arguments, broken checkpoints and signals: a clear message and exit
2 (never a traceback), or for SIGINT / SIGTERM a checkpoint, summary.json (status interrupted) and
the resume command, and a resume that finishes the run."""
import json
import signal
import subprocess
import sys
import time

import h5py
import pytest

from coupler.cli import main
from tests.conftest import ROOT, case

DB = case("dam_break_2d.yaml")


def test_threads_out_of_range_is_a_clear_error(tmp_path, capsys):
    for n in ("-1", "1000"):
        assert main(["--threads", n, "check", DB]) == 2
        assert "--threads" in capsys.readouterr().err


def test_unwritable_out_fails_before_compiling(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    t0 = time.perf_counter()
    assert main(["run", DB, "--out", str(blocker / "run"), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 10.0       # refused before the solver is built and compiled


def test_resume_refuses_what_is_not_a_checkpoint(tmp_path, capsys):
    assert main(["run", DB, "--out", str(tmp_path / "r"), "--quiet", "--set", "time.end=0.002",
                 "--set", "output.every=0.001"]) == 0
    ckpt = tmp_path / "r" / "checkpoints" / (tmp_path / "r" / "checkpoints" / "latest").read_text().strip()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(ckpt.read_bytes()[:200])
    zeroed = tmp_path / "zeroed.h5"
    zeroed.write_bytes(b"\0" * 4096)
    frame = tmp_path / "r" / "frames" / "frame_00000.h5"
    for bad in (tmp_path / "missing.h5", tmp_path / "r" / "checkpoints", truncated, zeroed, frame):
        assert main(["resume", str(bad)]) == 2, bad
        err = capsys.readouterr().err
        assert "checkpoint" in err and "Traceback" not in err, err
    for end in ("-1", "nan", "inf", "0.001"):
        assert main(["resume", str(ckpt), "--end", end]) == 2
        assert "--end" in capsys.readouterr().err
    # a fresh --out lacks the run's frames
    assert main(["resume", str(ckpt), "--out", str(tmp_path / "fresh"), "--end", "0.004"]) == 2
    assert "missing" in capsys.readouterr().err
    # the stored scene edited (dx changed) no longer matches its particles: refused, not run
    edited = tmp_path / "edited.h5"
    edited.write_bytes(ckpt.read_bytes())
    with h5py.File(edited, "r+") as f:
        f.attrs["scene"] = str(f.attrs["scene"]).replace("dx: 0.0", "dx: 0.00", 1)
    assert main(["resume", str(edited)]) == 2
    assert "stored scene was edited" in capsys.readouterr().err


def test_stale_temporary_files_are_removed_at_start(tmp_path, capsys):
    """A killed run's <file>.tmp-PID (PID no longer alive) is removed when the next run or resume
    starts in that folder; a live process's temporary file is kept."""
    out = tmp_path / "r"
    (out / "frames").mkdir(parents=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = out / "frames" / f"frame_00003.h5.tmp-{dead.pid}"
    stale.write_bytes(b"partial")
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    live = out / f"summary.json.tmp-{alive.pid}"
    live.write_text("{")
    try:
        assert main(["run", DB, "--out", str(out), "--quiet", "--set", "time.end=0.001"]) == 0
    finally:
        alive.kill()
    assert not stale.exists() and live.exists()
    assert "removed 1 temporary file" in capsys.readouterr().out


def test_compare_on_a_fluid_run_is_a_clear_error(tmp_path, capsys):
    assert main(["run", DB, "--out", str(tmp_path / "r"), "--quiet", "--set", "time.end=0.001"]) == 0
    assert main(["compare", str(tmp_path / "r")]) == 2
    assert "coupled run" in capsys.readouterr().err


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_at_a_step_writes_checkpoint_and_resumes(tmp_path, sig, code):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "coupler.cli", "--threads", "1", "run", DB, "--out", str(out),
           "--set", "time.end=0.05", "--set", "output.progress=false"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    # wait until the loop runs (the first frame and checkpoint are written before step 1)
    deadline = time.time() + 300
    while not (out / "checkpoints" / "latest").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "sphdem resume" in err, err
    summary = json.load(open(out / "summary.json"))
    assert summary["status"] == "interrupted" and 0 < summary["time"] < 0.05
    ckpt = err.split("sphdem resume ")[-1].strip().split()[0]
    with h5py.File(ckpt, "r") as f:
        assert json.loads(f.attrs["scalars"])["t"] == pytest.approx(summary["time"])
    res = subprocess.run([sys.executable, "-m", "coupler.cli", "--threads", "1", "resume", ckpt, "--quiet"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert json.load(open(out / "summary.json"))["status"] == "completed"


def test_full_disk_stops_cleanly_and_keeps_earlier_files(tmp_path, monkeypatch, capsys):
    """The disk fills after a few files: the run stops with one message naming what could not be
    written and the last complete frame and checkpoint, exit 4, no partial or temporary file."""
    import collections
    import glob
    import shutil as _shutil

    from sph import output
    real = _shutil.disk_usage
    calls = {"n": 0}

    def filling(path):
        calls["n"] += 1
        u = real(path)
        return collections.namedtuple("usage", "total used free")(u.total, u.used, 0 if calls["n"] > 8 else u.free)

    monkeypatch.setattr(output.shutil, "disk_usage", filling)
    out = tmp_path / "run"
    code = main(["run", DB, "--out", str(out), "--quiet", "--set", "time.end=0.01", "--set", "output.every=0.001"])
    err = capsys.readouterr().err
    assert code == 4, err
    assert "output failed" in err and "bytes free" in err and "last frame" in err and "Traceback" not in err
    assert not glob.glob(str(out / "**" / "*.tmp-*"), recursive=True)
    for path in glob.glob(str(out / "frames" / "*.h5")):
        assert output.read_frame(path)["fluid"]["x"].shape[0] == 3200
    latest = (out / "checkpoints" / "latest").read_text().strip()
    output.read_checkpoint(str(out / "checkpoints" / latest))


def test_kill_9_leaves_valid_files_and_resumes_bit_for_bit(tmp_path):
    """SIGKILL mid-run (no handler can run): every frame and checkpoint on disk is complete, and
    a resume from the newest checkpoint ends with the same final frame, bit for bit, as a run
    that was never killed (one thread both, so the summation order is the same)."""
    import numpy as np

    from sph import output
    sets = ["--set", "time.end=0.03", "--set", "output.every=0.005", "--set", "output.checkpoint_every=0.01",
            "--set", "output.progress=false", "--set", "report.type=none"]
    ref, out = tmp_path / "ref", tmp_path / "killed"
    base = [sys.executable, "-m", "coupler.cli", "--threads", "1", "run", DB]
    subprocess.run(base + ["--out", str(ref), "--quiet"] + sets, cwd=ROOT, check=True, timeout=600)
    proc = subprocess.Popen(base + ["--out", str(out), "--quiet"] + sets, cwd=ROOT)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        ck = sorted((out / "checkpoints").glob("checkpoint_*.h5")) if (out / "checkpoints").exists() else []
        if len(ck) >= 2:                          # t = 0 and t = 0.01 written: kill mid-way to 0.02
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    for path in (out / "frames").glob("frame_*.h5"):
        output.read_frame(str(path))
    for path in (out / "checkpoints").glob("checkpoint_*.h5"):
        output.read_checkpoint(str(path))
    latest = out / "checkpoints" / (out / "checkpoints" / "latest").read_text().strip()
    subprocess.run([sys.executable, "-m", "coupler.cli", "--threads", "1", "resume", str(latest), "--quiet"],
                   cwd=ROOT, check=True, timeout=600)
    last = sorted((ref / "frames").glob("frame_*.h5"))[-1].name
    a, b = output.read_frame(str(ref / "frames" / last)), output.read_frame(str(out / "frames" / last))
    assert a["time"] == b["time"]
    for name in ("x", "velocity", "density"):
        np.testing.assert_array_equal(a["fluid"][name], b["fluid"][name], err_msg=name)
