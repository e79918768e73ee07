site_name: jaxfsi
site_description: Differentiable 2D fluid-structure interaction in JAX (WCSPH fluid, NMM solid)
docs_dir: docs
# the README and docs link benchmarks/results/*.png where GitHub finds them; the hook serves
# them to the site under results/ (no copy in docs/ to drift)
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              ignore_init_summary: true
              warn_unknown_params: false
              warn_missing_types: false
              warnings: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
nav:
  - Home: index.md
  - Concepts: concepts.md
  - Scenes: scenes.md
  - Your own FSI scene: fsi-scene.md
  - Validation: validation.md
  - Accuracy and cost: accuracy.md
  - Stability: stability.md
  - Gradients and calibration: gradients.md
  - Fracture: fracture.md
  - Performance: performance.md
  - Command line: cli.md
  - What a run leaves behind: outputs.md
  - ParaView: paraview.md
  - Restart: restart.md
  - Probes: probes.md
  - Case files: case-files.md
  - API reference:
      - api/index.md
      - Running: api/driver.md
      - Outputs: api/outputs.md
      - Building scenes: api/scene.md
      - Fluid (SPH): api/sph.md
      - Solid (NMM): api/nmm.md
      - Coupling: api/coupling.md
      - Built-in scenes: api/scenes.md
      - Calibration: api/calibration.md
      - Tools: api/tools.md
