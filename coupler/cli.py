"""Command line: `sphdem run | check | resume | schema`."""
import argparse
import os
import sys

from coupler.schema import SceneError


def _threads(n):
    if n:
        import numba

        import sph.jit  # noqa: F401  (sets the threading-layer priority before the pool starts)
        numba.set_num_threads(n)


def make_run(scene, out, quiet=False):
    """The run a scene needs: DEM-only scenes never touch the SPH solver."""
    from coupler.dem_scene import has_dem
    if has_dem(scene) and scene["fluid_blocks"]:
        from coupler.coupled_run import CoupledRun
        return CoupledRun(scene, out, quiet=quiet)
    if has_dem(scene):
        from coupler.dem_run import DEMRun
        return DEMRun(scene, out, quiet=quiet)
    from coupler.driver import Run
    return Run(scene, out, quiet=quiet)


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


def cmd_run(args):
    from coupler.scene import load_scene
    scene = load_scene(args.scene, args.set)
    out = args.out or os.path.join("out", scene["name"])
    prepare_out(out, scene, args.overwrite)
    make_run(scene, out, quiet=args.quiet).execute()
    return 0


def cmd_ensemble(args):
    from coupler import ensemble
    from coupler.scene import load_scene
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


def cmd_check(args):
    from coupler.dem_scene import has_dem
    from coupler.driver import Run, describe
    from coupler.scene import build_fluid_problem, load_scene
    from sph.solver import FluidSolver
    scene = load_scene(args.scene, args.set)
    if has_dem(scene) and scene["fluid_blocks"]:
        from coupler.coupled_run import CoupledRun
        print(CoupledRun(scene, os.devnull, quiet=True).describe())
        print("scene OK")
        return 0
    if has_dem(scene):
        from coupler.dem_run import DEMRun
        print(DEMRun(scene, os.devnull, quiet=True).describe())
        print("scene OK")
        return 0
    cfg, x, rho, v, walls = build_fluid_problem(scene)
    Run.check_fixed_dt(cfg)
    print(describe(scene, FluidSolver(cfg, x, rho, v, walls)))
    print("scene OK")
    return 0


def cmd_resume(args):
    import yaml

    from coupler.schema import resolve
    from sph.output import read_checkpoint
    _, _, scene_yaml = read_checkpoint(args.checkpoint)
    scene = resolve(yaml.safe_load(scene_yaml))
    if args.end is not None:
        scene["time"]["end"] = args.end
    out = args.out or os.path.dirname(os.path.dirname(os.path.abspath(args.checkpoint)))
    run = make_run(scene, out, quiet=args.quiet)
    run.restore(args.checkpoint)
    run.execute(fresh=False)
    return 0


def cmd_compare(args):
    from coupler.compare import compare_runs, describe
    png = args.out or os.path.join(os.path.dirname(os.path.normpath(args.runs[0])) or ".", "comparison.png")
    print(describe(compare_runs(args.runs, png), png))
    return 0


def cmd_schema(args):
    from coupler.schema import reference_markdown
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
    c = sub.add_parser("check", help="validate a scene and print what it implies, without running")
    c.add_argument("scene")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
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
    d = sub.add_parser("schema", help="print the scene reference (markdown) generated from the schema")
    d.add_argument("--write", metavar="FILE")
    d.set_defaults(fn=cmd_schema)
    return p


def main(argv=None):
    args = parser().parse_args(argv)
    _threads(args.threads)
    from sph.stability import InstabilityError
    try:
        return args.fn(args)
    except SceneError as exc:
        print(f"sphdem: scene error: {exc}", file=sys.stderr)
        return 2
    except InstabilityError as exc:
        print(f"sphdem: {exc}", file=sys.stderr)
        print("sphdem: frames and checkpoints written before the failure are kept; see failure.json.", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
