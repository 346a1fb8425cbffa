site_name: TowCable
site_description: Optimal reel control of an aircraft-towed flexible cable for snatch pickups, on an FMI 2.0 model
site_author: TowCable developers
repo_url: https://github.com/towcable/towcable
edit_uri: ""
copyright: MIT licence, TowCable developers
strict: true
exclude_docs: |
  *.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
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

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # the repository's root: optimizer/, fmu_build/, fmi/ and model/ install as
          # towcable.optimizer and so on, which a source checkout does not lay out
          paths: [.]
          options:
            extensions:
              - docs/doctest_blocks.py:DoctestBlocks
            show_root_full_path: false
            show_root_heading: true
            show_source: false
            show_signature_annotations: true
            members_order: source
            docstring_style: google
            merge_init_into_class: true

nav:
  - Home: index.md
  - User guide:
      - Scenarios: scenarios.md
      - Scripting: scripting.md
  - Design notes:
      - The model: model.md
      - The optimiser: optimizer.md
      - Captures and snatch loads: captures.md
      - Guidance: guidance.md
      - Studies: studies.md
      - Run logs: logs.md
      - The FMU for other tools: fmu.md
      - The cable in three dimensions: three-d.md
      - Architecture: architecture.md
      - Tests: tests.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Overview: api/index.md
      - Scenarios: api/scenario.md
      - Solving: api/solve.md
      - Plans: api/plan.md
      - The FMU alone: api/standalone.md
      - Guidance: api/guidance.md
      - Logs: api/logs.md
      - Studies: api/studies.md
