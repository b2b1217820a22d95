"""`sphdem validate` (coupler/studies/validate.py): the paper's cases run whole and their section
of docs/validation.md regenerated from the runs.  Here on the impact case alone (0.01 s), into a
copy of a docs folder: the section is written between its markers, a second run replaces it
(one section, the hand-written rest kept), the plot is copied, and the figure it reports is the
physics: with no gravity, walls or supports the DEM's total momentum holds to round-off."""
import json

from coupler.cli import main
from coupler.studies import validate


def test_validate_regenerates_its_section_from_the_runs(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "validation.md").write_text("# Validation\n\nHand-written notes that stay.\n")
    for _ in range(2):
        assert main(["--threads", "1", "validate", "impact_2d", "--out", str(tmp_path / "runs"),
                     "--docs", str(docs)]) == 0
    text = (docs / "validation.md").read_text()
    assert text.startswith("# Validation\n")
    assert text.count(validate.BEGIN) == 1 and text.count(validate.END) == 1
    assert text.index(validate.END) < text.index("Hand-written notes that stay.")
    assert "### impact_2d (low-velocity impact)" in text and "![impact_2d](validation/impact_2d.png)" in text
    assert (docs / "validation" / "impact_2d.png").stat().st_size > 5000
    assert "/tmp" not in text.split(validate.BEGIN)[1]            # no run folder's path in the docs
    rows = json.loads((tmp_path / "runs" / "validation.json").read_text())
    assert [r["case"] for r in rows] == ["impact_2d"] and rows[0]["summary"]["status"] == "completed"
    change = float(next(line for line in rows[0]["lines"] if "total momentum" in line)
                   .split("largest change ")[1].split(" ")[0])
    assert change < 1e-9                                          # momentum conserved (measured ~1e-15)


def test_validate_refuses_an_unknown_case(tmp_path, capsys):
    assert main(["validate", "no_such_case", "--out", str(tmp_path), "--docs", str(tmp_path)]) == 2
    assert "unknown case" in capsys.readouterr().err


def test_the_static_tank_section_reads_its_probes_against_rho_g_d(tmp_path):
    """validate.static_tank_plot on a run folder whose probes read exactly ρ g d from t = 0.5 s
    on (the case's scene, gravity left at its default): no error at any sensor; a sensor that
    reads 2% high says +2%."""
    import yaml

    from conftest import case
    from coupler.scene.load import load_scene
    scene = load_scene(case("static_tank_2d.yaml"), [])
    assert scene["gravity"] is None                    # the default, 9.81 m/s² down
    (tmp_path / "scene.resolved.yaml").write_text(yaml.safe_dump(scene))
    depth = scene["fluid_blocks"][0]["max"][1] - scene["fluid_blocks"][0]["min"][1]
    sensors = [p for p in scene["probes"] if p["type"] == "pressure"]
    rho, g = scene["fluid"]["density"], 9.81
    lines = ["# probes", "time_s," + ",".join(f"pressure_{p['name']}_Pa" for p in sensors)]
    for t in (0.0, 0.5, 0.75, 1.0):
        vals = [rho * g * (depth - p["point"][1]) * (1.02 if k == 0 else 1.0) for k, p in enumerate(sensors)]
        lines.append(f"{t}," + ",".join(repr(v) for v in vals))
    (tmp_path / "probes.csv").write_text("\n".join(lines) + "\n")
    errors = validate.static_tank_plot(str(tmp_path), str(tmp_path / "p.png"))
    assert set(errors) == {p["name"] for p in sensors}
    first, *rest = [errors[p["name"]] for p in sensors]
    assert abs(first - 0.02) < 1e-12 and all(abs(e) < 1e-12 for e in rest)
