"""What every run writes besides its parts' data: the frames' metadata, the end of a run (summary
and report), the exclusions log (excluded.csv) and its summary line."""
from coupler import VERSION


def run_meta(scene, scene_yaml):
    """Metadata every frame of a run carries: version, git revision, the resolved scene."""
    from sph.output import git_revision
    return {"sphdem_version": VERSION, "git_revision": git_revision(), "scene": scene_yaml,
            "scene_name": scene["name"]}


def finish_run(run, make_report):
    """The end of every driver's `execute`: the 'completed' summary.json, the scene's report
    (make_report(scene, out_dir) -> dict or None) added to it, the summary printed unless the
    run is quiet.  Returns the summary."""
    import json
    import os

    from sph.output import write_text_atomic
    summary = run.write_summary("completed")
    rep = make_report(run.scene, run.out_dir)
    if rep:
        summary["report"] = rep
        write_text_atomic(os.path.join(run.out_dir, "summary.json"), json.dumps(summary, indent=2))
    if not run.quiet:
        run.print_summary(summary)
    return summary


EXCLUDED_HEADER = ("# fluid particles taken out of the fluid (stability.on_violation: exclude), each once\n"
                   "time_s,step,id,reason,x_m,y_m,z_m,rho_over_rho0,mass_kg,momentum_x,momentum_y,momentum_z\n")


def write_exclusions(path, solver):
    """Append the solver's new exclusion records to excluded.csv (header on first write)."""
    import os
    recs = solver.take_exclusions()
    if not recs:
        return
    new = not os.path.exists(path)
    with open(path, "a") as fh:
        if new:
            fh.write(EXCLUDED_HEADER)
        for r in recs:
            x = list(r["x"]) + [0.0] * (3 - len(r["x"]))
            mom = list(r["momentum"]) + [0.0] * (3 - len(r["momentum"]))
            fh.write(f"{r['time']:.9g},{r['step']},{r['id']},{r['reason']},{x[0]:.9g},{x[1]:.9g},{x[2]:.9g},"
                     f"{r['rho_over_rho0']:.6g},{r['mass']:.6g},{mom[0]:.6g},{mom[1]:.6g},{mom[2]:.6g}\n")


def excluded_line(excluded):
    """The summary's line about excluded fluid, '' when none was excluded."""
    if not excluded.get("particles"):
        return ""
    share = excluded["mass"] / excluded["mass_start"] if excluded["mass_start"] else 0.0
    return (f"excluded {excluded['particles']} fluid particle(s), {100 * share:.3g}% of the fluid mass "
            "(excluded.csv)")


MACH_WARNING = 0.2   # |v|/c_s above which the summary warns (twice the weakly compressible design value)


def mach_line(extremes, sound_speed):
    """The summary's warning when the flow outran its numerical sound speed, '' otherwise.
    Weak compressibility (eq. 46) assumes |v| <= c_s / 10: the density error grows as (|v|/c_s)^2
    in steady flow and as |v|/c_s where a fast jet meets a wall (the acoustic estimate ρ c v), so
    a run whose largest speed passed MACH_WARNING c_s needs a larger fluid.max_velocity."""
    mach = extremes.get("speed_over_c_max") or 0.0
    if mach <= MACH_WARNING:
        return ""
    v = mach * sound_speed
    return (f"warning: the flow reached |v| = {v:.3g} m/s = {mach:.2f} c_s (c_s = {sound_speed:.3g} m/s); weak "
            f"compressibility holds for |v| <= 0.1 c_s (density errors grow as (|v|/c_s)^2, and as |v|/c_s where a "
            f"jet meets a wall): set fluid.max_velocity to at least {v:.2g} m/s "
            "(c_s = fluid.sound_speed_factor x fluid.max_velocity)")
