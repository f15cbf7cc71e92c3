# make demo: simulate the paper's Sect. 6.3 set-up and write out/paper_sect6_3/
# make test: the whole test suite, notebooks included
# Both create .venv on first use and install the project into it.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/orbital-contact run diagrams/scenarios/paper_sect6_3.yaml --out out/paper_sect6_3

test: $(STAMP)
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) out .pytest_cache

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py
