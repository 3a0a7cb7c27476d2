# pre-commit install   (once, in a checkout set up with `bash scripts/setup.sh --test`)
# The same checks as CI (.ci/run), with the versions pyproject's `lint` extra pins; they run
# the tools of .venv, so nothing is fetched from outside the package registries.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (the whole package, as configured in pyproject.toml)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types: [python]
