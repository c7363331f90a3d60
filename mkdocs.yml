site_name: rodnet
site_description: Differentiable numerical continuation for networks of elastic strips (Kirchhoff rods), in JAX
strict: true
theme:
  name: mkdocs
docs_dir: docs
site_dir: site
exclude_docs: |
  _ext/
markdown_extensions:
  - admonition
  - toc:
      permalink: true
  - tables
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/_ext/rst_markup.py:RstMarkup
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            heading_level: 3
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Install: guide/install.md
      - Command line: guide/cli.md
      - Python API: guide/python.md
      - HDF5 layout: guide/hdf5.md
      - Scenes: guide/scenes.md
      - Network files: guide/network-files.md
      - Adding a node kind: guide/node-kinds.md
      - How the code is laid out: guide/architecture.md
  - The paper's numbers: paper-numbers.md
  - Findings:
      - findings/2026-12-22-deflation.md
      - findings/2026-12-22-fifteen-census.md
      - findings/2026-12-22-derivative-kernels.md
      - findings/2026-12-22-killed-runs-flat-strips-compile.md
      - findings/2026-12-22-blas-threads.md
      - findings/2026-12-22-location-accuracy.md
      - findings/2026-12-22-location-cost.md
      - findings/2026-12-22-overcurvature.md
      - findings/2026-12-22-ring-census.md
      - findings/2026-12-22-step-kernel-compile.md
      - findings/2026-12-22-chord-and-startup.md
      - findings/2026-12-22-exported-kernels.md
      - findings/batch.md
      - findings/design.md
      - findings/fifteen-refinement.md
      - findings/fifteen-ring.md
      - findings/integrate.md
      - findings/networks.md
      - findings/ring-phase.md
      - findings/ring-stability.md
      - findings/ring-states.md
      - findings/ring.md
      - findings/run-times.md
      - findings/stability-cost.md
      - findings/test-run-times.md
  - API reference:
      - continuation: api/continuation.md
      - rodnet, the model: api/rodnet-model.md
      - rodnet, scenes: api/rodnet-scenes.md
      - rodnet, analysis and CLI: api/rodnet-analysis.md
      - rodnet.studies: api/rodnet-studies.md
