# fine2coarse: `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# torch must come first, as a CPU build on disk; a bare `torch` requirement would pull a CUDA build.
TORCH  ?= torch==2.13.0
# Off-screen rendering everywhere make runs something (tests, demo, benchmarks).
export VTK_DEFAULT_OPENGL_WINDOW ?= vtkEGLRenderWindow
export PYVISTA_OFF_SCREEN ?= true
export PYVISTA_JUPYTER_BACKEND ?= static

.PHONY: help env test test-fast demo lab bench data checkpoints results sync clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-12s %s\n", $$1, $$2}'

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q $(TORCH)
	$(BIN)/pip install -q -e '.[dev]'
	touch $@

env: $(BIN)/.installed  ## build the virtual environment in .venv

test: env  ## build the environment and run the whole test suite
	$(BIN)/python -m pytest

test-fast: env  ## the suite without notebooks, browser and slow workflows
	$(BIN)/python -m pytest -m "not slow and not browser"

demo: env  ## build the environment and run the main job on the bundled samples (TRAIN=1 retrains first)
ifdef TRAIN
	$(BIN)/python scripts/make_checkpoints.py --out outputs/checkpoints
	$(BIN)/fine2coarse demo --out outputs --data data_samples/shapes --checkpoints outputs/checkpoints
else
	$(BIN)/fine2coarse demo --out outputs
endif

lab: env  ## open the course in JupyterLab, with live 3D views (PyVista's trame backend; the tests use static PNGs)
	PYVISTA_JUPYTER_BACKEND=trame $(BIN)/jupyter lab notebooks/

bench: env  ## speed and memory benchmarks (writes outputs/bench.json)
	$(BIN)/python benchmarks/run.py --out outputs/bench.json

data: env  ## regenerate data_samples/ exactly from the generators
	$(BIN)/python scripts/make_data_samples.py

checkpoints: env  ## retrain the shipped CPU checkpoints in data_samples/checkpoints/
	$(BIN)/python scripts/make_checkpoints.py

results: env  ## re-measure the bundled studies into docs/results/*.json and refill the tables quoting them
	OMP_NUM_THREADS=1 $(BIN)/python scripts/make_results.py

sync: env  ## re-pair notebooks/*.py with their .ipynb (jupytext)
	$(BIN)/jupytext --sync notebooks/*.py notebooks/solutions/*.py

clean:  ## remove outputs and caches (keeps .venv)
	rm -rf outputs .pytest_cache
