site_name: nfexp
site_description: Adaptive neuro-fuzzy hybrid position/force control of a constrained two-link manipulator
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
nav:
  - Home: index.md
  - The model and its equations: model.md
  - Experiments and results: experiments.md
  - Runs and records: runs.md
  - Configuration reference: config.md
  - Studies: studies.md
  - FMU export and co-simulation: fmu.md
  - Other FMI tools: fmi-tools.md
  - Review: review.md
  - Architecture: architecture.md
  - Tests: tests.md
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
