# The two commands a new machine needs: `make demo` (the paper's scene) and `make test`.
PY      := .venv/bin/python
MPIRUN  := OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun -n 2
PYTEST  := $(PY) -m pytest -q

.PHONY: setup demo test test-serial test-mpi lint clean bench-turek bench-turek-periodic \
	bench-work-precision bench-stress

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup
	$(PYTEST) tests --ignore=tests/mpi
	$(MPIRUN) $(PYTEST) tests/mpi

test-serial: setup
	$(PYTEST) tests --ignore=tests/mpi

test-mpi: setup
	$(MPIRUN) $(PYTEST) tests/mpi

bench-turek: setup          # the steady cases, minutes
	.venv/bin/fsi-contact bench turek --levels 0 1 -o results/bench/turek

bench-turek-periodic: setup # CFD3, CSM3, FSI2, FSI3 to their end times: hours (README)
	.venv/bin/fsi-contact bench turek --cases cfd3 csm3 fsi2 fsi3 --levels 0 1 \
		-o results/bench/turek-periodic

bench-work-precision: setup
	.venv/bin/fsi-contact bench work-precision -o results/bench/work-precision

bench-stress: setup         # the stress maps of the paper's scene, both methods: hours
	.venv/bin/fsi-contact stress configs/seed_new.yaml --limit 900 --dt-check \
		-o results/stress/seed_new
	.venv/bin/fsi-contact stress configs/seed_new_damped.yaml --set time.adaptive=false \
		--set time.dt=0.002 --limit 3000 --dt-check -o results/stress/seed_new_damped
	.venv/bin/fsi-contact stress configs/seed_default.yaml --limit 900 \
		-o results/stress/seed_default

lint: setup
	.venv/bin/ruff check fsi_contact tests

clean:
	rm -rf results build *.egg-info
