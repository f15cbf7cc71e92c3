# make demo: the paper's observer comparison (Sect. 6.3, Figs. 3-4), written to out/paper_fig3_fig4/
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
	$(BIN)/orbital-contact compile-kernels
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/orbital-contact run diagrams/scenarios/paper_fig3_fig4.yaml --out out/paper_fig3_fig4

test: $(STAMP)
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) out .pytest_cache

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py
