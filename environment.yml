# Conda users: `conda env create -f environment.yml && conda activate fine2coarse`.
# Every dependency lives in pyproject.toml; this file only provides Python and pip.
# For a CPU-only torch, run `pip install torch --index-url https://download.pytorch.org/whl/cpu`
# inside the environment before creating it, or let pip pick the default (CUDA) build.
name: fine2coarse
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e .[dev]
