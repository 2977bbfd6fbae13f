# `make docs`: the guides of docs/ and an API reference drawn from the docstrings (mkdocstrings), built offline
# with --strict into .cache/site (ignored by git).
site_name: videodrive
site_description: Dashcam videos as reinforcement-learning driving environments, and the benchmark that runs agents on them.
docs_dir: docs
site_dir: .cache/site
# The hook and its folder are part of the build, not pages of the site.
exclude_docs: |
  _hooks/
hooks:
  - docs/_hooks/site_text.py
theme:
  name: mkdocs
  # No web fonts or scripts fetched from elsewhere: the built site reads offline.
  highlightjs: false
  locale: en
nav:
  - Home: README.md
  - Guides:
      - The MDP as implemented: design.md
      - Perception: perception.md
      - The result store: bench.md
      - Adapters: adapters.md
      - Measurements: measurements.md
  - API reference:
      - Environment: api/envs.md
      - Driving metrics: api/driving.md
      - Perception: api/perception.md
      - Highway adapters: api/highway.md
      - Agents: api/agents.md
      - Benchmark: api/bench.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: info
  unrecognized_links: warn
  anchors: info
