# The API reference, built from the docstrings: `pip install -e '.[docs]' && mkdocs build`
# (tests/docs/test_api_reference.py builds it with --strict).
site_name: pdg_pin
site_description: Tune PD + gravity compensation controllers for URDF robot arms from their dynamics bounds.
docs_dir: docs
site_dir: site
use_directory_urls: false
nav:
  - Home: index.md
  - Guides:
      - Tuning: tuning.md
      - Bounds: bounds.md
      - Simulation: simulation.md
      - A real arm: real-arm.md
      - Export: export.md
      - Sweeps: sweeps.md
      - Views: views.md
      - URDF intake: urdf.md
      - Closed chains: closed-chains.md
      - The paper and its errata: paper.md
      - Errors: errors.md
  - API reference:
      - Top level: api/index.md
      - Layers: api/layers.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Changes: changes.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # several parameters share one entry ("kp, kd: ..."), which griffe reads as one name
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
validation:
  links:
    # the guides link to files of the checkout (tests, benchmarks, the README) by path
    not_found: info
    unrecognized_links: info
