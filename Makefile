# The two commands of the README: `make demo` and `make test`.
VENV ?= .venv
export VENV

.PHONY: setup demo test bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(VENV)/bin/vrc demo

test: export VRC_SETUP_TESTS = 1
test: setup
	$(VENV)/bin/python -m pytest -q

bench: setup
	$(VENV)/bin/vrc bench all

clean:
	rm -rf $(VENV) .pytest_cache
