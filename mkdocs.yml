site_name: jaxwalk
site_description: Differentiable passive dynamic walkers in JAX
repo_url: https://github.com/jaxwalk/jaxwalk
docs_dir: docs
strict: true
# The notebooks' scripts and their tools are sources, not pages.
exclude_docs: |
  notebooks/*.py
  notebooks/jupytext.toml

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Getting started: index.md
  - The model and its equations: model.md
  - Methods: methods.md
  - Reliability of gait finding: reliability.md
  - Benchmarks: benchmarks.md
  - The paper's study: reproduce/report.md
  - Architecture: architecture.md
  - Notebooks:
      - Quick start: notebooks/01_quickstart.ipynb
      - Speed gradients: notebooks/02_speed_gradients.ipynb
      - The paper's study: notebooks/03_paper_study.ipynb
      - Stability: notebooks/04_stability.ipynb
      - Design by gradient ascent: notebooks/05_design.ipynb
      - Stability atlas and the fastest stable walker: notebooks/06_stability_atlas.ipynb
      - Basins, scuffing and chaos: notebooks/07_basins_scuffing_chaos.ipynb
  - API:
      - Gaits and derivatives: api/gaits.md
      - Walkers: api/walkers.md
      - Studies: api/studies.md
      - Results, solvers, files: api/support.md

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
