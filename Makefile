# The two commands of the README: `make demo` and `make test`.
VENV ?= .venv
export VENV

.PHONY: setup demo test bench clean

setup:
	@bash scripts/setup.sh

demo: export PYTHONDONTWRITEBYTECODE =
demo: setup
	$(VENV)/bin/vrc demo

# Two pytest-xdist workers per core (TEST_WORKERS): about half of the suite's time is waiting
# (sessions paced to their clips and simulated answers, servers, browsers), which a second
# worker per core fills (2 cores: 934 s with one worker a core, 681 s with two). worksteal:
# each worker starts on its own share of the tests (so module fixtures run once) and takes
# tests from the others when its share is done.
# One OpenBLAS thread per process (vrc sets the same for its own commands): the workers and
# the processes they start already fill the cores, and idle BLAS threads spin.
# Bytecode cached (PYTHONDONTWRITEBYTECODE empty): where the environment sets it, as some
# containers do, every worker rewrites the tests' asserts and every `vrc` process compiles the
# project again (7.7 -> 3.8 CPU s for each worker's collection alone).
# VRC_TEST_CPU=FILE make test: each test's CPU seconds into FILE, the 25 largest printed at the end.
TEST_WORKERS ?= $(shell echo $$(( 2 * $$(nproc) )))
test: export PYTHONDONTWRITEBYTECODE =
test: export VRC_SETUP_TESTS = 1
test: export OPENBLAS_NUM_THREADS ?= 1
test: setup
	$(VENV)/bin/python -m pytest -q -n $(TEST_WORKERS) --dist worksteal --durations=25

bench: setup
	$(VENV)/bin/vrc bench all

clean:
	rm -rf $(VENV) .pytest_cache
