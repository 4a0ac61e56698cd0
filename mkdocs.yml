site_name: stylize
site_description: Filtered local spot noise on the GPU for textures, photographs, videos, meshes and live frames
docs_dir: docs
site_dir: site
strict: true

# docs/preset.schema.json is a symbolic link to the shipped JSON Schema of presets, so that
# the site publishes the file the package ships.
# docs/samples is a symbolic link to the repository's samples/ folder: the pages show the
# same pictures as README.md, one copy of each, and mkdocs copies them through the link.
exclude_docs: |
  samples/**/*.md
  samples/**/*.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default

nav:
  - Home: index.md
  - Jobs:
      - Textures: textures.md
      - Composite textures: composites.md
      - Photographs: photos.md
      - Video: video.md
      - Live frames: live.md
      - Meshes: meshes.md
      - pyrender scenes: pyrender.md
      - The browser app: app.md
      - The cluster: cluster.md
      - Benchmarks: benchmarks.md
  - Reference:
      - Preset format: presets.md
      - Python API: api.md
      - Limits: limits.md
  - Internals:
      - The maths: MATH.md
      - Architecture: ARCHITECTURE.md
      - Contributing: contributing.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
      slugify: !!python/object/apply:pymdownx.slugs.slugify
        kwds:
          case: lower
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

hooks:
  - scripts/mkdocs_hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            extensions:
              - scripts/mkdocs_hooks.py:SphinxRoles
            show_submodules: false
            filters: ["!^_"]
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            docstring_style: sphinx
            heading_level: 2
