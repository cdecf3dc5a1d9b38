# The two commands a new machine needs: `make demo` (the paper's scene) and `make test`.
PY      := .venv/bin/python
MPIRUN  := OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun -n 2
PYTEST  := $(PY) -m pytest -q

.PHONY: setup demo test test-serial test-mpi test-example lint docs clean bench-turek \
	bench-turek-periodic bench-work-precision bench-stress bench-output

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup
	$(PYTEST) tests --ignore=tests/mpi
	$(MPIRUN) $(PYTEST) tests/mpi
	$(PY) examples/quickstart.py results/quickstart

test-serial: setup
	$(PYTEST) tests --ignore=tests/mpi

test-mpi: setup
	$(MPIRUN) $(PYTEST) tests/mpi

test-example: setup         # the Python API example (also the last step of `make test`)
	$(PY) examples/quickstart.py results/quickstart

docs: setup                 # docs/configuration.md from the config classes
	$(PY) -m fsi_contact.config_reference > docs/configuration.md

bench-turek: setup          # the steady cases, minutes
	.venv/bin/fsi-contact bench turek --levels 0 1 -o results/bench/turek

bench-turek-periodic: setup # CFD3, CSM3, FSI2, FSI3 to their end times: hours (docs/verification.md)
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

bench-output: setup         # seconds per output time over 2,000 of them (flat: ratio ~1)
	$(PY) -P scripts/bench_field_output.py configs/turek_hron_csm3.yaml 2000

lint: setup
	.venv/bin/ruff check fsi_contact tests

clean:
	rm -rf results build *.egg-info
