site_name: pfields
site_description: Exact, fast Perspective Fields (per-pixel Up vector and Latitude) in NumPy
repo_url: https://github.com/pfields/pfields
edit_uri: ""
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

nav:
  - Home: index.md
  - Conventions: conventions.md
  - Cameras and fields: fields.md
  - Camera models: cameras.md
  - Batches and backends: backends.md
  - Transforms: transforms.md
  - Metrics: metrics.md
  - Interop: interop.md
  - Calibration: calibration.md
  - Panoramas and training data: panoramas.md
  - Undistort and straighten: reproject.md
  - Datasets on a cluster: cluster.md
  - Torch layer: torch.md
  - Pictures: viz.md
  - Testing helpers: testing.md
  - Applications: applications.md
  - Command line: cli.md
  - Performance: performance.md
  - Architecture: architecture.md
  - Reliability: reliability.md
  - Gallery: gallery.md
  - API reference:
      - Cameras: api/cameras.md
      - Fields and files: api/fields.md
      - Conventions: api/conventions.md
      - Transforms: api/transforms.md
      - Metrics: api/metrics.md
      - Calibration: api/calibration.md
      - Panoramas: api/panorama.md
      - Interop: api/interop.md
      - Testing helpers: api/testing.md
      - Torch layer: api/torch.md
      - Pictures: api/viz.md
      - Applications: api/applications.md
      - Jobs: api/jobs.md

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
