"""sphdem's coupler: scenes, drivers, reports."""

VERSION = "0.1.0"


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
