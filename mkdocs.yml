# The documentation site: `make docs` builds it into site/ (strict: a broken link, a missing page or a page left
# out of the nav fails), `make docs-serve` serves it at http://127.0.0.1:8000. Offline: no web fonts, no plugin
# that needs the network. The home page is README.md and the pages under reference/ are generated from the code
# at build time (docs/hooks.py, scripts/gen_docs.py).
site_name: mobman-mj
site_description: A MuJoCo/Pinocchio testbed for motion/force control of wheeled mobile manipulators
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
  __pycache__/
hooks:
  - docs/hooks.py
watch:
  - README.md
  - scripts/gen_docs.py
  - mobman_mj
  - controllers

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy
  palette:
    - scheme: default
      toggle: { icon: material/brightness-7, name: dark mode }
    - scheme: slate
      toggle: { icon: material/brightness-4, name: light mode }

plugins:
  - search

markdown_extensions:
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The testbed:
      - One control step: control-step.md
      - The robot: robot.md
      - The ideal world and the errata: ideal-world.md
      - "A real robot: TIAGo": tiago.md
      - What it shows, and its limits: findings.md
  - Using it:
      - Running scenarios: running.md
      - Writing a scenario file: scenario-files.md
      - Bringing your own law: own-law.md
      - Bringing your own robot: robot-files.md
      - "User laws' errors, and what is refused": user-law-errors.md
      - Faults and disturbances: faults.md
      - Sensors and actuators as they are: hardware.md
      - A law that survives the map: soft-law.md
      - Sweeps: sweeps.md
      - Sweep limits: sweep-limits.md
      - "Gymnasium environments: residual learning": gym.md
      - Opening a recording: recordings.md
  - Outputs:
      - Metrics and provenance: metrics.md
      - "Rows, diff and replay": rows.md
      - Baselines: baselines.md
  - Engineering:
      - Same numbers on every CPU: portable.md
      - Tests: tests.md
      - Speed and memory: speed.md
      - Scripts: scripts.md
  - Reference:
      - Command line: reference/cli.md
      - Scenario keys: reference/scenario.md
      - Gains: reference/gains.md
      - Fault kinds: reference/faults.md
      - Sweep keys: reference/sweep.md
      - Robot description keys: reference/robot.md
