"""docs/validation.md holds every committed sweep result's table as generated from its results file
(coupler/studies/sweep_tables.py): the docs and benchmarks/results/accuracy/ cannot drift apart."""
import os

import pytest

from coupler.studies import sweep_tables

DOC = os.path.join(sweep_tables.ROOT, "docs", "validation.md")


def test_every_sweep_table_in_the_docs_is_its_results_file():
    differ, missing = sweep_tables.stale(DOC)
    assert not differ, f"docs/validation.md: tables that differ from their results (run `make docs`): {differ}"
    assert not missing, f"committed sweep results with no table in docs/validation.md: {missing}"
    assert len(sweep_tables.blocks(open(DOC).read())) >= 9


def test_refresh_rewrites_a_stale_table_and_names_a_missing_file(tmp_path):
    """A block edited by hand is rewritten from its file; a block whose file is gone is an error
    naming the file, and the docs are left as they were."""
    res = tmp_path / "benchmarks" / "results" / "accuracy" / "demo_case"
    res.mkdir(parents=True)
    (res / "demo_case.md").write_text("# demo_case: run time against error\n\np = 1.\n\n| run |\n|---|\n| a |\n")
    path = "benchmarks/results/accuracy/demo_case/demo_case.md"
    doc = tmp_path / "v.md"
    doc.write_text(f"intro\n{sweep_tables.begin(path)}\nedited by hand\n{sweep_tables.end(path)}\nafter\n")
    assert sweep_tables.stale(str(doc), str(tmp_path)) == ([path], [])
    assert sweep_tables.refresh(str(doc), str(tmp_path)) == [path]
    assert doc.read_text() == (f"intro\n{sweep_tables.begin(path)}\np = 1.\n\n| run |\n|---|\n| a |\n"
                               f"{sweep_tables.end(path)}\nafter\n")
    assert sweep_tables.stale(str(doc), str(tmp_path)) == ([], [])
    (res / "demo_case.md").unlink()
    before = doc.read_text()
    with pytest.raises(FileNotFoundError, match="demo_case.md"):
        sweep_tables.refresh(str(doc), str(tmp_path))
    assert doc.read_text() == before
