site_name: kkl-bench
site_description: A reproducible benchmark suite for data-driven nonlinear (KKL) state observers
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: sphinx
            show_root_heading: true
            members_order: source
hooks:
  - docs/hooks.py
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Sweeps: sweeps.md
  - The results table: results-table.md
  - Configuration:
      - Guide: configuration-guide.md
      - Reference: configuration.md
  - Systems: systems.md
  - Methods: methods.md
  - Certificates:
      - LipSDP and the exact constant: certificates.md
      - Theorem 1 and its validity: theorem1.md
  - Applying an observer to a recording: estimate.md
  - Studies:
      - The paper's case study: studies/paper.md
      - The Qube hardware: studies/qube.md
      - The Lipschitz designs: studies/designs.md
  - Extending: extending.md
  - Performance: performance.md
  - Layout: layout.md
  - API reference: api.md
