# sphdem — every target sets itself up first (scripts/setup.sh is idempotent).
PY := .venv/bin/python
SETUP := bash scripts/setup.sh

.PHONY: setup demo test validate bench ensembles stress docs clean

setup:
	@$(SETUP)

demo: setup
	$(PY) -m coupler.cli run cases/fpsi_failure_2d.yaml --out out/demo_fpsi_strong
	$(PY) -m coupler.cli run cases/fpsi_failure_2d.yaml --out out/demo_fpsi_weak \
		--set dem_structures[0].tensile_strength=2.0e4 --set dem_structures[0].shear_strength=4.0e4
	$(PY) -m coupler.cli compare out/demo_fpsi_strong out/demo_fpsi_weak --out out/demo_fpsi_comparison.png

# two workers (pytest-xdist) share the cores and the compile work; tests that share a module
# fixture stay on one worker (tests/conftest.py).  Each worker computes on one numba thread
# (tests/conftest.py, pytest_configure; tests of the thread count set their own), and OpenMP
# threads wait passively, so an idle pool does not spin against the other worker's compute.
TEST_WORKERS ?= 2
test: setup
	OMP_WAIT_POLICY=PASSIVE $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --durations=15 tests

# the paper's cases whole (their section of docs/validation.md and docs/validation/*.png are
# regenerated from these runs), then the long validation tests
validate: setup
	$(PY) -m coupler.cli validate
	$(PY) -m pytest -q -m validate tests

bench: setup
	$(PY) benchmarks/run_all.py

# every case as an 8-member ensemble (hours on 2 cores; rows kept as each case finishes)
ensembles: setup
	$(PY) benchmarks/ensembles.py --members 8

stress: setup
	$(PY) -m coupler.cli stress --full

# the scene reference from the schema, and the sweeps' tables in docs/validation.md from
# benchmarks/results/accuracy/ (coupler/studies/sweep_tables.py)
docs: setup
	$(PY) -m coupler.cli schema --write docs/scene_reference.md
	$(PY) -m coupler.studies.sweep_tables docs/validation.md

clean:
	rm -rf out .pytest_cache
