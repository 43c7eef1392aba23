site_name: oscbudget
site_description: Monte-Carlo error budgets for the oscillogyro in an inertial navigation system
docs_dir: docs
theme:
  name: readthedocs
  navigation_depth: 3
# docs/hooks.py draws the profile reference from oscbudget.config.fields and includes CHANGELOG.md
hooks:
  - docs/hooks.py
# the figure script, the hooks and the output generator are not pages
exclude_docs: |
  *.py
  __pycache__/
nav:
  - Home: index.md
  - User guide: guide.md
  - Profile reference: profile.md
  - Physics:
      - The physics and the seed paper: physics.md
      - Equations: equations.md
  - Datasheet: datasheet.md
  - Gate: gate.md
  - Allocate: allocate.md
  - Compare: compare.md
  - Report: report.md
  - Performance: performance.md
  - Architecture: architecture.md
  - API: api.md
  - Nomenclature: nomenclature.md
  - Changelog: changelog.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
validation:
  links:
    anchors: warn
