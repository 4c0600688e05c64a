# One virtual environment for everything. torch is installed first and pinned: it comes from
# a local CPU wheel here, and an unpinned torch would download a multi-GB CUDA build.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: env demo test lint bench clean

$(BIN)/courtnav: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

env: $(BIN)/courtnav

demo: env
	$(BIN)/courtnav demo --out demo-out

# pytest exits 5 when it collects no test; that must fail, and it does here since make
# passes any non-zero code through.
test: env
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

lint: env
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) demo-out .pytest_cache
