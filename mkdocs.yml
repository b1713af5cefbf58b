# The documentation site: `mkdocs build --strict` (offline: no web fonts, no external assets).
# tests/test_docs_site.py builds it in the test suite, so a broken link or a stale reference fails CI.
site_name: fxtquad
site_description: Quadrotor trajectory-tracking control -- the fixed-time integral backstepping paper, reproduced and corrected, and a benchmark of controllers on the same vehicles.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false          # no Google Fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 2
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  nav:
    omitted_files: warn   # strict: a docs page missing from the nav fails the build
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Using fxtquad:
      - Scenarios: scenarios.md
      - Vehicles: vehicles.md
      - Against real flights: validation.md
      - Environment: environment.md
      - Outputs: outputs.md
      - Metrics: metrics.md
      - Campaigns: campaigns.md
      - Tuning: tuning.md
      - The benchmark: benchmark.md
      - Leaderboard: leaderboard.md
      - Export to C: export-c.md
      - Gymnasium environments: gym.md
      - Performance: performance.md
  - Controllers:
      - Writing and using controllers: controllers.md
      - Fixed-time integral backstepping: fxt-ibs.md
      - Disturbance observers: observer.md
  - The paper:
      - Errata: paper-errata.md
      - Claims audit: claims-audit.md
  - Plants:
      - The rigid body: rigid-body.md
      - Parts of one's own: plugins.md
  - API reference:
      - Simulation: api/simulation.md
      - Controllers: api/control.md
      - Blocks and registries: api/blocks.md
      - Scenarios: api/scenario.md
      - Metrics: api/metrics.md
      - Tuning: api/tuning.md
      - Benchmark: api/bench.md
      - Report sections: api/reports.md
      - Gymnasium environments: api/envs.md
extra:
  generator: false
