# Hooks that run on `git commit` once installed with `pre-commit install` (the `dev` extra brings pre-commit's
# tools: jupytext and ruff). Both hooks are local: they run the tools of the active environment, no download.
repos:
  - repo: local
    hooks:
      - id: jupytext-sync
        name: jupytext --sync (notebook pairs)
        entry: jupytext --sync
        language: system
        files: ^notebooks/.*\.(py|ipynb)$
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
