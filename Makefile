# make demo: the paper's observer comparison (Sect. 6.3, Figs. 3-4), written to out/paper_fig3_fig4/
# make test: the whole test suite, notebooks included
# make docs: the user guide and API reference, built into docs/_build/html (warnings are errors)
# All create .venv on first use and install the project into it.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench docs clean

DOCS_STAMP := $(VENV)/.docs-installed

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

$(DOCS_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[test,docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	rm -rf docs/_build docs/reference/generated
	$(BIN)/python -m sphinx -b html -W --keep-going -n -q docs docs/_build/html

clean:
	rm -rf $(VENV) out .pytest_cache docs/_build docs/reference/generated

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py
