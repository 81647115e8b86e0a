# The two commands of the README: `make demo` and `make test`.
VENV ?= .venv
export VENV

.PHONY: setup demo test bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(VENV)/bin/vrc demo

# One pytest-xdist worker per core; worksteal: each worker starts on its own half of the tests
# (so module fixtures run once) and takes tests from the other when its half is done.
# VRC_TEST_CPU=FILE make test: each test's CPU seconds into FILE, the 25 largest printed at the end.
test: export VRC_SETUP_TESTS = 1
test: setup
	$(VENV)/bin/python -m pytest -q -n auto --dist worksteal --durations=25

bench: setup
	$(VENV)/bin/vrc bench all

clean:
	rm -rf $(VENV) .pytest_cache
