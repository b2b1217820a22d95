"""Reports: the figures and error measures written after a run (`report.type` in the scene).

The registry below is the one list of report types: the scene schema's choices for report.type,
the check that a report fits the scene's kind (fluid, dem, coupled) and the dispatch after a run
all read it.  It names each report's function as "module:function" and imports nothing, so the
scene layer can read it without importing the reports (which read scenes).  A new report is a
function in fluid.py, dem.py or coupled.py plus one `register(...)` line here.
"""
import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Report:
    name: str
    kind: str           # the scene kind whose run writes it: fluid | dem | coupled
    target: str         # "module:function"; function(scene, out_dir) -> dict

    @property
    def module(self):
        return importlib.import_module(self.target.split(":")[0])


REPORTS = {}


def register(name, kind, target):
    REPORTS[name] = Report(name, kind, target)


def kinds():
    """report type -> the scene kind whose run writes it."""
    return {name: r.kind for name, r in REPORTS.items()}


def make_report(scene, out_dir):
    """The scene's report after its run (None for report.type none)."""
    r = REPORTS.get(scene["report"]["type"])
    if r is None:
        return None
    return getattr(r.module, r.target.split(":")[1])(scene, out_dir)


def describe(rep):
    """A few human-readable lines of a report (its module's describe)."""
    r = REPORTS.get((rep or {}).get("type"))
    return r.module.describe(rep) if r is not None else ""


register("dam_break_front", "fluid", "coupler.reports.fluid:dam_break_front")
register("granular_collapse", "dem", "coupler.reports.dem:granular_collapse")
register("tension_test", "dem", "coupler.reports.dem:tension_test")
register("cantilever", "dem", "coupler.reports.dem:cantilever")
register("restitution", "dem", "coupler.reports.dem:restitution")
register("sedimentation", "coupled", "coupler.reports.coupled:sedimentation")
register("packed_bed", "coupled", "coupler.reports.coupled:packed_bed")
register("two_phase_dam_break", "coupled", "coupler.reports.coupled:two_phase_dam_break")
register("elastic_gate", "coupled", "coupler.reports.coupled:elastic_gate")
register("structure_failure", "coupled", "coupler.reports.coupled:structure_failure")
