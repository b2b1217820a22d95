"""Command line: `sphdem run | check | resume | schema`."""
import argparse
import math
import os
import sys

from coupler.scene.schema import SceneError


def _threads(n):
    """numba threads of this process: --threads, or all cores (under mpiexec: the cores of the
    machine shared among the ranks mpiexec started on it)."""
    from sph.decomposition import launched_ranks, ranks_on_this_machine
    if not n and launched_ranks()[0] > 1:
        import numba

        import sph.jit  # noqa: F401
        numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS // ranks_on_this_machine()))
    if n:
        import numba

        import sph.jit  # noqa: F401  (sets the threading-layer priority before the pool starts)
        if not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
            raise SceneError(f"--threads: got {n}; allowed 1..{numba.config.NUMBA_NUM_THREADS} (this machine's "
                             "cores; 0 or no option = all).")
        numba.set_num_threads(n)


def remove_stale_temporaries(out):
    """Temporary files a killed run left in --out are removed before a run starts (and said)."""
    from sph.output import remove_stale_temporaries as remove
    gone = remove(out)
    if gone:
        print(f"sphdem: removed {len(gone)} temporary file(s) a stopped run left in {out} "
              f"(first {os.path.relpath(gone[0], out)})")


def check_writable(out):
    """The output folder can be made and written, checked before anything compiles."""
    try:
        os.makedirs(out, exist_ok=True)
        probe = os.path.join(out, f".sphdem-write-test-{os.getpid()}")
        with open(probe, "w") as fh:
            fh.write("ok")
        os.remove(probe)
    except OSError as exc:
        raise SceneError(f"--out {out!r}: cannot write there ({exc.strerror or exc}); give a folder you can "
                         "write to.") from None


def make_run(scene, out, quiet=False):
    """The run a scene needs (coupler/run: one loop, the scene's parts)."""
    from coupler.run import make_run as compose
    return compose(scene, out, quiet=quiet)


RUN_OUTPUTS = ("frames", "checkpoints", "snapshots")


def prepare_out(out, scene, overwrite):
    """Refuse an output folder that holds another scene's run unless --overwrite (then its run
    files are removed; nothing else in the folder is touched)."""
    import glob
    import shutil
    resolved = os.path.join(out, "scene.resolved.yaml")
    if not os.path.exists(resolved):
        return
    import yaml
    try:
        with open(resolved) as fh:
            other = (yaml.safe_load(fh) or {}).get("name")
    except (OSError, yaml.YAMLError, UnicodeDecodeError, AttributeError):
        other = "?"
    if other == scene["name"] and not overwrite:
        return                          # the same scene again: a fresh run replaces its files
    if not overwrite:
        raise SceneError(f"--out {out!r} holds a run of scene {other!r}, not {scene['name']!r}; give another --out "
                         "or --overwrite to replace it.")
    for d in RUN_OUTPUTS:
        shutil.rmtree(os.path.join(out, d), ignore_errors=True)
    for pattern in ("*.csv", "*.xdmf", "*.png", "summary.json", "failure.json", "front_errors.json",
                    "scene.resolved.yaml"):
        for path in glob.glob(os.path.join(out, pattern)):
            os.remove(path)


def output_failure(out, exc):
    """The message for a run whose output could not be written: what failed, and the last complete
    frame and checkpoint (everything written before is valid)."""
    import glob
    latest = os.path.join(out, "checkpoints", "latest")
    try:
        ckpt = os.path.join(out, "checkpoints", open(latest).read().strip())
    except OSError:
        ckpt = None
    frames = sorted(glob.glob(os.path.join(out, "frames", "frame_*.h5")))
    return (f"sphdem: output failed: {exc}. The run stopped; every file written before is complete: last frame "
            f"{frames[-1] if frames else 'none'}, last checkpoint {ckpt or 'none'}"
            + (f" (resume with: sphdem resume {ckpt} once there is space)" if ckpt else "") + ".")


def execute_run(run, out, fresh=True):
    """run.execute(fresh) (fresh=False: a restored run resumes), a failed write turned into OutputFailed."""
    from sph.output import OutputError
    try:
        return run.execute(fresh)
    except (OutputError, OSError) as exc:
        raise OutputFailed(output_failure(out, exc)) from None


class OutputFailed(Exception):
    """A run stopped because its output could not be written (exit 4)."""


def cmd_run(args):
    from coupler.scene.load import load_scene
    scene = load_scene(args.scene, args.set)
    out = args.out or os.path.join("out", scene["name"])
    check_writable(out)
    prepare_out(out, scene, args.overwrite)
    remove_stale_temporaries(out)
    execute_run(make_run(scene, out, quiet=args.quiet), out)
    return 0


def cmd_ensemble(args):
    from coupler.studies import ensemble
    from coupler.scene.load import load_scene
    scene = load_scene(args.scene, args.set)
    if args.members < 1:
        raise SceneError(f"--members: got {args.members}; need at least 1.")
    out = args.out or os.path.join("out", f"ensemble_{scene['name']}")
    os.makedirs(out, exist_ok=True)
    jobs = args.jobs or max(1, os.cpu_count() or 1)
    rows = ensemble.run_members(args.scene, scene, args.set, args.members, out, jobs)
    spread = ensemble.spread_of(rows)
    ensemble.write_tables(out, scene["name"], rows, spread)
    print(ensemble.describe(rows, spread))
    return 0 if all(r["status"] == "completed" for r in rows) else 3


def cmd_stress(args):
    from coupler.studies import stress
    names = [st.name for st in stress.scenes()]
    unknown = [n for n in args.only if n not in names]
    if unknown:
        raise SceneError(f"--only: unknown stress scene {unknown[0]!r}; allowed: {', '.join(names)}.")
    out = args.out or os.path.join("out", "stress")
    check_writable(out)
    rows = stress.run_all(out, full=args.full, threads=args.threads or 1, only=args.only)
    print(stress.markdown(rows))
    return 0 if all(r["outcome"] != "FAILED" for r in rows) else 3


def cmd_crossverify(args):
    from coupler.studies import crossverify
    from dem_adapters import registry
    known = [n for n in registry.names() if n != "fake"]
    engines = [e.strip() for e in args.backends.split(",") if e.strip()] if args.backends else None
    for e in engines or []:
        if e not in known:
            raise SceneError(f"--backends: unknown engine {e!r}; allowed: {', '.join(known)}.")
    engines = engines or crossverify.installed_engines()
    if "reference" not in engines:
        engines = ["reference"] + engines          # every row is measured against it
    unknown = [n for n in args.only if n not in crossverify.SCENES]
    if unknown:
        raise SceneError(f"--only: unknown crossverify scene {unknown[0]!r}; allowed: {', '.join(crossverify.SCENES)}.")
    members = crossverify.MEMBERS if args.members is None else args.members
    if members < 1:
        raise SceneError(f"--members: got {members}; allowed: an integer >= 1 (members per engine of the "
                         f"chaotic scenes: {', '.join(crossverify.CHAOTIC)}).")
    out = args.out or os.path.join("out", "crossverify")
    check_writable(out)
    rows, histories, walls = crossverify.run(engines, out, scenes=args.only or None, members=members)
    table = crossverify.write(rows, engines, walls, out)
    crossverify.plot(histories, out)
    print(table)
    failed = [(r.scene, r.quantity, e) for r in rows for e in engines
              if (e != "reference" and r.passed(e) is False) or (e == "reference" and e in r.failed)]
    print(f"\n{len(failed)} comparison(s) outside their tolerance" if failed else "\nevery comparison within its tolerance")
    return 0 if not failed else 1


def cmd_bench_accuracy(args):
    from coupler.studies import accuracy
    cases = args.cases or list(accuracy.CASES)
    out = args.out or os.path.join("out", "bench_accuracy")
    check_writable(out)
    if args.levels:                              # whole numbers stay whole (cantilever rows; labels)
        args.levels = [int(v) if float(v).is_integer() else v for v in args.levels]
    if args.levels and not all(math.isfinite(v) and v > 0 for v in args.levels):
        raise SceneError(f"--levels: got {args.levels}; resolution levels are numbers > 0 (a/dx, rows, steps per contact).")
    if args.levels and any(b != 2 * a for a, b in zip(args.levels, args.levels[1:])):
        raise SceneError(f"--levels: got {args.levels}; each level must be twice the one before (the spacing halves).")
    for name in cases:
        try:
            accuracy.sweep(name, out, levels=args.levels, log=lambda line: print(line, flush=True), reuse=args.reuse)
        except RuntimeError as exc:              # a run of the sweep failed: its own message and log
            print(f"sphdem: bench accuracy {name}: {exc}", file=sys.stderr)
            return 3
        print(f"{name}: {os.path.join(out, name, name)}.csv, .png, .md")
    return 0


def cmd_bench_costs(args):
    from coupler.studies import stage_costs
    out = args.out or os.path.join("out", "bench_costs")
    check_writable(out)
    try:
        stage_costs.measure(out, log=lambda line: print(line, flush=True))
    except RuntimeError as exc:
        print(f"sphdem: bench costs: {exc}", file=sys.stderr)
        return 3
    print(f"stage costs: {os.path.join(out, 'stage_costs')}.md, .json")
    return 0


def cmd_validate(args):
    from coupler.studies import validate
    names = [c for c, _, _ in validate.CASES]
    unknown = [c for c in args.cases if c not in names]
    if unknown:
        raise SceneError(f"validate: unknown case(s) {unknown}; the paper's cases: {', '.join(names)}.")
    out = args.out or os.path.join("out", "validate")
    check_writable(out)
    check_writable(os.path.join(args.docs, "validation"))
    try:
        validate.validate(out, args.docs, threads=args.threads or 2, cases=args.cases or None,
                          log=lambda line: print(line, flush=True))
    except RuntimeError as exc:                 # a case's run failed: its own message and log
        print(f"sphdem: validate: {exc}", file=sys.stderr)
        return 3
    print(f"validation: {os.path.join(args.docs, 'validation.md')} (the generated section), plots in "
          f"{os.path.join(args.docs, 'validation')}/")
    return 0


def cmd_check(args):
    from coupler.scene.load import load_scene
    from dem_adapters import registry
    if args.engines:
        print("DEM engines (dem.engine):")
        print("\n".join(registry.report()))
        if args.scene is None:
            return 0
    if args.scene is None:
        raise SceneError("check: give a scene file (or --engines to list the DEM engines).")
    scene = load_scene(args.scene, args.set)
    print(make_run(scene, os.devnull, quiet=True).describe())
    print("scene OK")
    return 0


def read_checkpoint_checked(path):
    """(arrays, scalars, scene YAML) of a checkpoint, or a SceneError naming what is wrong."""
    from sph.output import read_checkpoint, stored_scene_edited
    if not os.path.exists(path):
        raise SceneError(f"checkpoint {path!r} does not exist (checkpoints are in <run>/checkpoints/, the newest "
                         "named in checkpoints/latest).")
    if os.path.isdir(path):
        raise SceneError(f"checkpoint {path!r} is a folder; give a checkpoint_*.h5 file (the newest is named in "
                         "checkpoints/latest).")
    try:
        arrays, scalars, scene_yaml = read_checkpoint(path)
    except (OSError, KeyError, ValueError) as exc:
        raise SceneError(f"checkpoint {path!r} cannot be read as a sphdem checkpoint ({exc}); it may be truncated, "
                         "or a frame rather than a checkpoint. Use an earlier checkpoint_*.h5.") from None
    if "t" not in scalars or not any(k.startswith(("fluid/", "dem/")) for k in arrays):
        raise SceneError(f"checkpoint {path!r} holds no run state (a frame rather than a checkpoint?).")
    if stored_scene_edited(path):
        raise SceneError(f"checkpoint {path!r}: its stored scene was edited after the checkpoint was written (its "
                         "SHA-256 no longer matches); a run resumes only with the scene its particles were made "
                         "from. Change time.end with --end, or start a new run from the edited scene.")
    return arrays, scalars, scene_yaml


def cmd_resume(args):
    import math

    import yaml

    from coupler.scene.schema import resolve
    _, scalars, scene_yaml = read_checkpoint_checked(args.checkpoint)
    scene = resolve(yaml.safe_load(scene_yaml))
    if args.end is not None:
        if not math.isfinite(args.end) or args.end <= scalars["t"]:
            raise SceneError(f"--end: got {args.end}; it must be a finite time after the checkpoint's "
                             f"t = {scalars['t']:.6g} s.")
        scene["time"]["end"] = args.end
    run_dir = os.path.dirname(os.path.dirname(os.path.abspath(args.checkpoint)))
    out = args.out or run_dir
    missing = [rel for _, rel in scalars.get("frames", []) if not os.path.exists(os.path.join(out, rel))]
    if missing:
        raise SceneError(f"--out {out!r}: the checkpoint's run wrote {len(missing)} frame(s) there that are "
                         f"missing (first {missing[0]}); resume into the run's own folder {run_dir!r}, or copy it.")
    check_writable(out)
    remove_stale_temporaries(out)
    run = make_run(scene, out, quiet=args.quiet)
    try:
        run.restore(args.checkpoint)
    except (KeyError, ValueError, IndexError) as exc:
        raise SceneError(f"checkpoint {args.checkpoint!r}: its arrays do not fit its stored scene ({exc}); it was "
                         "written by another version or its contents were changed.") from None
    execute_run(run, out, fresh=False)
    return 0


def cmd_compare(args):
    from coupler.reports.compare import compare_runs, describe
    for d in args.runs:
        if not os.path.exists(os.path.join(d, "coupling_series.csv")) or \
                not os.path.exists(os.path.join(d, "summary.json")):
            raise SceneError(f"compare: {d!r} is not the folder of a finished coupled run (it needs coupling_series.csv "
                             "and summary.json; fluid-only and DEM-only runs have no bonds to compare).")
    png = args.out or os.path.join(os.path.dirname(os.path.normpath(args.runs[0])) or ".", "comparison.png")
    print(describe(compare_runs(args.runs, png), png))
    return 0


def cmd_schema(args):
    from coupler.scene.schema import reference_markdown
    text = reference_markdown()
    if args.write:
        with open(args.write, "w") as fh:
            fh.write(text + "\n")
    else:
        print(text)
    return 0


def parser():
    p = argparse.ArgumentParser(prog="sphdem", description="SPH-DEM fluid-particle-structure simulations")
    p.add_argument("--threads", type=int, default=0, help="number of compute threads (default: all cores)")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    r.add_argument("--out", help="output folder (default out/<scene name>)")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--overwrite", action="store_true", help="replace a run of another scene in --out")
    r.set_defaults(fn=cmd_run)
    e = sub.add_parser("ensemble", help="run a scene as N perturbed members and print the spread of its outcome")
    e.add_argument("scene")
    e.add_argument("--members", type=int, default=8)
    e.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    e.add_argument("--out", help="output folder (default out/ensemble_<scene name>)")
    e.add_argument("--jobs", type=int, default=0, help="compute threads busy at once over the members (default: the number of cores)")
    e.set_defaults(fn=cmd_ensemble)
    t = sub.add_parser("stress", help="run adversarial scenes: each must end bounded or with a diagnosis")
    t.add_argument("--out", help="output folder (default out/stress)")
    t.add_argument("--full", action="store_true", help="the long scenes at 10^6 / 10^5 steps (default 10^4)")
    t.add_argument("--only", action="append", default=[], metavar="NAME", help="run only this scene (repeatable)")
    t.set_defaults(fn=cmd_stress)
    x = sub.add_parser("crossverify", help="run the reference DEM and the other engines on a fixed set of scenes "
                       "and compare them (table and overlay plots)")
    x.add_argument("--backends", help="comma-separated engines (default: every installed one); the reference is "
                   "always included")
    x.add_argument("--only", action="append", default=[], metavar="SCENE", help="run only this scene (repeatable)")
    x.add_argument("--out", help="output folder (default out/crossverify)")
    x.add_argument("--members", type=int, default=None, metavar="N", help="members per engine of the chaotic scenes "
                   "(the dry collapse; member k jittered by 1e-6 of the radius, seed k): the rows compare their "
                   "means (default crossverify.MEMBERS, 4)")
    x.set_defaults(fn=cmd_crossverify)
    c = sub.add_parser("check", help="validate a scene and print what it implies, without running")
    c.add_argument("scene", nargs="?")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    c.add_argument("--engines", action="store_true", help="list the DEM engines, usable or not (and how to install)")
    c.set_defaults(fn=cmd_check)
    s = sub.add_parser("resume", help="continue a run from a checkpoint")
    s.add_argument("checkpoint")
    s.add_argument("--out", help="output folder (default: the checkpoint's run folder)")
    s.add_argument("--end", type=float, help="new end time [s]")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(fn=cmd_resume)
    k = sub.add_parser("compare", help="compare finished runs of a scene (broken bonds over time, first break)")
    k.add_argument("runs", nargs="+", help="output folders of finished coupled runs")
    k.add_argument("--out", help="figure path (default: comparison.png beside the first run)")
    k.set_defaults(fn=cmd_compare)
    b = sub.add_parser("bench", help="benchmarks users run: `bench accuracy` sweeps a case's resolution and cost knobs "
                       "and writes error against run time with the Pareto front; `bench costs` measures the stage "
                       "costs of the run-time estimate")
    bsub = b.add_subparsers(dest="bench", required=True)
    ba = bsub.add_parser("accuracy", help="run time against error of the cases with a reference")
    ba.add_argument("cases", nargs="*", metavar="CASE", help="cases to sweep (default: every case with a sweep)")
    ba.add_argument("--out", help="output folder (default out/bench_accuracy)")
    ba.add_argument("--levels", type=float, nargs="+", metavar="N", help="resolution levels, each twice the one before "
                    "(dam break: a/dx, default 20 40 80; restitution: steps per contact; every case's own by default)")
    ba.add_argument("--reuse", action="store_true", help="read a run again whose folder already holds it (completed "
                    "to the case's end) instead of rerunning it: to redo the analysis after a change of the norms")
    ba.set_defaults(fn=cmd_bench_accuracy)
    bc = bsub.add_parser("costs", help="measure this machine's stage costs (the run-time estimate of `sphdem check`)")
    bc.add_argument("--out", help="output folder (default out/bench_costs)")
    bc.set_defaults(fn=cmd_bench_costs)
    v = sub.add_parser("validate", help="run the paper's cases whole and regenerate their section of "
                       "docs/validation.md (`make validate`)")
    v.add_argument("cases", nargs="*", metavar="CASE", help="only these cases (default: all)")
    v.add_argument("--out", help="run folders (default out/validate)")
    v.add_argument("--docs", default="docs", help="folder of validation.md and its plots (default docs)")
    v.set_defaults(fn=cmd_validate)
    d = sub.add_parser("schema", help="print the scene reference (markdown) generated from the schema")
    d.add_argument("--write", metavar="FILE")
    d.set_defaults(fn=cmd_schema)
    return p


def main(argv=None):
    """The command; under mpiexec rank 0 runs it and the other ranks serve its distributed fluid
    (coupler/run/distributed.py), all exiting with rank 0's code."""
    from sph.decomposition import world
    comm = world()
    if comm is not None and comm.rank != 0:
        import contextlib

        from coupler.run.distributed import serve_rank
        try:
            with open(os.devnull, "w") as quiet, contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
                _threads(parser().parse_args(argv).threads)
        except (SystemExit, SceneError):
            pass                          # rank 0 reports it, and stops this rank
        return serve_rank(comm)
    code = 1
    try:
        code = _main(argv)
        return code
    except SystemExit as exc:             # argparse: --help, a usage error
        code = exc.code if isinstance(exc.code, int) else 2
        raise
    finally:
        from coupler.run.distributed import stop_ranks
        stop_ranks(code)


# the commands that run on several MPI ranks (the others start runs of their own, in-process or
# as subprocesses, and run on one process)
DISTRIBUTED_COMMANDS = ("run", "check", "resume", "schema", "compare")


def refuse_distributed_command(args, environ=None):
    """A command other than DISTRIBUTED_COMMANDS started by mpiexec on several ranks: a scene
    error naming the command and what to do."""
    from sph.decomposition import launched_ranks
    ranks, var = launched_ranks(environ)
    name = args.fn.__name__[len("cmd_"):].replace("_", " ")
    if ranks > 1 and name not in DISTRIBUTED_COMMANDS:
        raise SceneError(f"'sphdem {name}' was started on {ranks} MPI ranks ({var}={ranks}); it runs on one process "
                         "(its runs are started one by one). Under mpiexec use 'sphdem run', 'resume' or 'check'.")


def _main(argv):
    from coupler.run import interrupt
    args = parser().parse_args(argv)
    from dem_adapters.base import EngineError
    from sph.stability import InstabilityError
    try:
        refuse_distributed_command(args)
        _threads(args.threads)
        with interrupt.catching():
            return args.fn(args)
    except interrupt.Interrupted as exc:
        print(f"\nsphdem: {exc}; checkpoint {exc.checkpoint} and summary.json (status interrupted) written.\n"
              f"sphdem: resume with: sphdem resume {exc.checkpoint}", file=sys.stderr)
        return 130 if exc.signal_name == "SIGINT" else 143
    except OutputFailed as exc:
        print(str(exc), file=sys.stderr)
        return 4
    except SceneError as exc:
        print(f"sphdem: scene error: {exc}", file=sys.stderr)
        return 2
    except (InstabilityError, EngineError) as exc:
        print(f"sphdem: {exc}", file=sys.stderr)
        print("sphdem: frames and checkpoints written before the failure are kept; see failure.json.", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
