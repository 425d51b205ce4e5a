site_name: kkl-bench
site_description: A reproducible benchmark suite for data-driven nonlinear (KKL) state observers
docs_dir: docs
exclude_docs: |
  hooks.py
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
  - Systems:
      - Overview: systems/index.md
      - Lorenz: systems/lorenz.md
      - Van der Pol: systems/vanderpol.md
      - Reversed Duffing: systems/duffing.md
      - Rössler: systems/rossler.md
      - The bioreactor: systems/bioreactor.md
      - The Qube recordings: systems/qube.md
      - The double pendulum recording: systems/double_pendulum.md
  - Methods:
      - Overview: methods/index.md
      - Wang–Manchester (wm): methods/wm.md
      - Plain MLP (mlp): methods/mlp.md
      - Product of norms (pon): methods/pon.md
      - Spectral normalization (sn): methods/sn.md
      - Orthogonal (orth): methods/orth.md
      - Almost-orthogonal (aol): methods/aol.md
      - Kernel ridge regression (kernel): methods/kernel.md
      - Learning without the state (kpca_kkl): methods/kpca_kkl.md
      - The EDMD observer (edmd): methods/edmd.md
      - EKF and UKF: methods/kalman.md
      - Filters on a SINDy model: methods/sindy.md
      - Learned filter (kkl_learned): methods/kkl_learned.md
      - Sequence models (gru, ssm): methods/sequence.md
      - Particle filter (pf): methods/pf.md
  - Systems with inputs: inputs.md
  - Certificates:
      - LipSDP and the exact constant: certificates.md
      - Theorem 1 and its validity: theorem1.md
  - Statistics in the REPORTs: statistics.md
  - Applying an observer to a recording: estimate.md
  - Leaderboard:
      - Scoring an observer: leaderboard.md
      - "The leaderboard REPORT": results/leaderboard/REPORT.md
      - Tasks: tasks/index.md
  - Studies:
      - The paper's case study: studies/paper.md
      - "The paper's REPORT": results/paper/REPORT.md
      - The Qube hardware: studies/qube.md
      - "The Qube REPORT": results/qube/REPORT.md
      - The double pendulum: studies/pendulum.md
      - "The double pendulum REPORT": results/double_pendulum/REPORT.md
      - Systems with inputs: studies/inputs.md
      - "The inputs REPORT": results/inputs/REPORT.md
      - The Lipschitz designs: studies/designs.md
      - "The designs REPORT": results/designs/REPORT.md
      - Learned models and wrong models: studies/baselines.md
      - "The baselines REPORT": results/baselines/REPORT.md
      - The label budget: studies/labels.md
      - "The labels REPORT": results/labels/REPORT.md
      - Learned filters: studies/filters.md
      - "The filters REPORT": results/filters/REPORT.md
  - Extending: extending.md
  - Performance: performance.md
  - Layout: layout.md
  - API reference: api.md
