# The documentation site: `make docs` (mkdocs build --strict into build/site); `make test` builds it
# too. The results pages are the files `make results` generates in docs/, used as committed.
site_name: avp-opt
site_description: Active Visual Perching for quadrotors - planning, checking, simulating, exporting to C
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  font: false  # the system's fonts: the site loads nothing from elsewhere
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: light mode}
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions: [tools/griffe_docstrings.py]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            filters: ["!^_"]
hooks:
  # Runs every example of the public API's docstrings (doctest) before the build; a failing or
  # missing example fails it.
  - tools/docs_hooks.py
validation:
  nav:
    omitted_files: info
  links:
    not_found: warn
    anchors: warn
nav:
  - Home: index.md
  - Guide:
      - Quick start: guide/quickstart.md
      - Command line: guide/cli.md
      - Planner: guide/planner.md
      - Closed loop: guide/closed-loop.md
      - Viewer: guide/viewer.md
      - Nonlinear formulations: guide/formulations.md
      - C export: guide/c-export.md
      - Latency: guide/latency.md
      - Experiments: guide/experiments.md
      - Layout and versions: guide/development.md
  - Results:
      - All experiments: results.md
      - QP against SQP, 3.5 m wall: compare_3p5m/compare.md
      - Latency scaling: latency_scaling.md
  - API reference:
      - Top level: api/index.md
      - Scenario: api/scenario.md
      - Planner: api/planner.md
      - Trajectory: api/trajectory.md
      - Closed loop: api/avp.md
      - Simulator: api/sim.md
      - Compare: api/compare.md
      - C export: api/codegen.md
      - Viewer and episode file: api/view.md
      - Errors: api/errors.md
