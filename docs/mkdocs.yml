# The documentation site: `mkdocs build --strict -f docs/mkdocs.yml` (the `docs` extra), or
# `mkdocs serve -f docs/mkdocs.yml` to preview it. The site is built into docs/site/ (not kept in git).
site_name: walker
site_description: Larson's cirrus walker for Euplotes eurystomus, its exact simulator and the search for its best gaits
docs_dir: pages
site_dir: site
strict: true

theme:
  name: material
  font: false            # system fonts: the site loads nothing from the network
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: teal
      accent: deep orange

hooks:
  - hooks.py

extra_css:
  - stylesheets/extra.css

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - footnotes
  - def_list
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
      inline_syntax: [round]
      block_syntax: [square, begin]
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [..]
          options:
            extensions:
              - griffe_docstrings   # docs/griffe_docstrings.py: reStructuredText habits read as Markdown
            docstring_style: google
            docstring_options:
              warn_missing_types: false   # types live in the signatures, not in the docstrings
              warn_unknown_params: true    # a documented parameter the signature lacks is an error
            show_source: false
            show_submodules: true
            show_root_heading: true
            show_root_full_path: true
            show_object_full_path: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - Gait rules and joint commands: gait-rules.md
  - Planners: planners.md
  - Learning: learning.md
  - Research workflows: workflows.md
  - In the browser: browser.md
  - Dask clusters: dask.md
  - Results and benchmarks: results.md
  - File formats: file-formats.md
  - What survives what: faults.md
  - API reference:
      - api/index.md
      - walker: api/walker.md
      - gait_search: api/gait_search.md
  - Citing and licence: citing.md
  - Changelog: changelog.md
