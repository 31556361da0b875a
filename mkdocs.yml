# The manual in docs/, built by `make test` (tests/test_docs.py: mkdocs build --strict, offline).
# Build or serve it locally: .venv/bin/mkdocs build  |  .venv/bin/mkdocs serve
site_name: SATCOM antenna workbench
docs_dir: docs
site_dir: build/site
strict: true
use_directory_urls: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Commands:
      - commands/index.md
      - validate: commands/validate.md
      - run: commands/run.md
      - info: commands/info.md
      - view: commands/view.md
      - replay: commands/replay.md
      - compare-estimators: commands/compare-estimators.md
      - matrix: commands/matrix.md
      - compare: commands/compare.md
      - design: commands/design.md
      - check: commands/check.md
      - reproduce: commands/reproduce.md
      - sweep: commands/sweep.md
      - tune: commands/tune.md
      - bench: commands/bench.md
  - Scenarios:
      - Scenario files: scenarios.md
      - Scenario reference: reference/scenario.md
      - Shipped scenarios: reference/shipped.md
  - KPI glossary: reference/kpis.md
  - Models:
      - Overview: models.md
      - The plant beyond the paper: plant.md
      - Transmission and structure: transmission.md
      - Limits and cable wrap: limits.md
      - Disturbances: disturbances.md
      - Moving-base validation: validation.md
      - Sensors: sensors.md
      - Estimators: estimators.md
      - The terminal: terminal.md
      - Control design: control-design.md
      - RF receiver: rf.md
      - RF tracking: rf-tracking.md
  - Logs and viewing: logs.md
  - Failure behaviour: failures.md
  - Architecture:
      - How it is built: design.md
      - Writing a component: components.md
  - Benchmarks: benchmarks.md
  - Command-line reference: reference/cli.md
