# sphdem — every target sets itself up first (scripts/setup.sh is idempotent).
PY := .venv/bin/python
SETUP := bash scripts/setup.sh

.PHONY: setup demo test validate bench docs clean

setup:
	@$(SETUP)

demo: setup
	$(PY) -m coupler.cli run cases/fpsi_failure_2d.yaml --out out/demo_fpsi_strong
	$(PY) -m coupler.cli run cases/fpsi_failure_2d.yaml --out out/demo_fpsi_weak \
		--set dem_structures[0].tensile_strength=2.0e4 --set dem_structures[0].shear_strength=4.0e4
	$(PY) -m coupler.cli compare out/demo_fpsi_strong out/demo_fpsi_weak --out out/demo_fpsi_comparison.png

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
