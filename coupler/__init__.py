"""sphdem's coupler: scenes, drivers, reports."""

VERSION = "0.1.0"


def run_meta(scene, scene_yaml):
    """Metadata every frame of a run carries: version, git revision, the resolved scene."""
    from sph.output import git_revision
    return {"sphdem_version": VERSION, "git_revision": git_revision(), "scene": scene_yaml,
            "scene_name": scene["name"]}
