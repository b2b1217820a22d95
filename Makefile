# sphdem — every target sets itself up first (scripts/setup.sh is idempotent).
PY := .venv/bin/python
SETUP := bash scripts/setup.sh

.PHONY: setup demo test validate bench docs clean

setup:
	@$(SETUP)

demo: setup
	$(PY) -m coupler.cli run cases/dam_break_2d.yaml --out out/demo_dam_break_2d

test: setup
	$(PY) -m pytest -q tests

validate: setup
	$(PY) -m pytest -q -m validate tests

bench: setup
	$(PY) benchmarks/run_all.py

docs: setup
	$(PY) -m coupler.cli schema --write docs/scene_reference.md

clean:
	rm -rf out .pytest_cache
