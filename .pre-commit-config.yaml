# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install` runs, before
# each commit, the lint and type checks that .ci/run runs, with the same tools: the ruff and mypy
# of the active virtual environment (the test extra installs both), over the whole repository
# as CI does (mypy's files are set in pyproject.toml).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check .
        entry: ruff check .
        language: system
        types_or: [python, pyi]
        pass_filenames: false
      - id: ruff-format
        name: ruff format --check .
        entry: ruff format --check .
        language: system
        types_or: [python, pyi]
        pass_filenames: false
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
