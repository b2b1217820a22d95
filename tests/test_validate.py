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
