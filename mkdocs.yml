# Documentation: `pip install '.[docs]'` then `mkdocs build --strict` (or `mkdocs serve`).
site_name: ttcaf-pin
site_description: Sensorless force/position control of any URDF arm (TTCAF) on Pinocchio
docs_dir: docs
site_dir: site
# No `nav`: every page under docs/ is listed (index first, then by file name),
# so a new page needs no edit here.
theme:
  name: material
  font: false          # system fonts: the site loads nothing from outside
  features:
    - navigation.sections
    - content.code.copy
extra:
  generator: false     # no "made with" link
hooks:
  - tools/docs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
