# Local hooks only (`pre-commit install` once): each runs the tool installed in the project's venv
# by `make install-test` (the `test` extra), so no hook repository is downloaded. `make lint` runs
# the same three checks on the whole tree.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (the packages in [tool.mypy] files)
        entry: .venv/bin/mypy
        language: system
        types: [python]
        pass_filenames: false
      - id: lint-imports
        name: import layers (lint-imports)
        entry: .venv/bin/lint-imports
        language: system
        types: [python]
        pass_filenames: false
