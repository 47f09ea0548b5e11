# pre-commit install   (then ruff and mypy run on every commit, as `make lint` does)
# Each hook installs its tools from PyPI at the versions pinned here, which are those of pyproject's
# lint extras (tests/test_structure.py checks that they agree), so the hooks work on a fresh clone
# without `make`. mypy gets the packages whose types it reads; the others (h5py, matplotlib, scipy)
# it treats as untyped, as pyproject's ignore_missing_imports says.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.8"]
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format --check --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.8"]
        types: [python]
      - id: mypy
        name: mypy
        entry: mypy
        language: python
        additional_dependencies:
          - "mypy==2.5.0"
          - "types-PyYAML==6.0.12.20261217"
          - "pydantic==2.14.4"
          - "numpy==2.4.6"
          - "numba==0.68.1"
          - "typer==0.29.5"
          - "rich==15.0.0"
        pass_filenames: false
        types: [python]
