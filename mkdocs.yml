# The manual: `make docs` builds it into site/ with `mkdocs build --strict`, which
# turns every warning below (a link to a page or an anchor that does not exist, a page
# left out of the nav) into an error.
site_name: hrcplan
site_description: Human-robot collaborative task planning that anticipates failures
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - toc.follow
    - content.code.copy

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn

nav:
  - Home: index.md
  - Commands: commands.md
  - File formats: formats.md
  - Bringing a domain from another project: peers.md
  - The controller and sensing: controller.md
  - The live protocol (run, world): live.md
  - The operator console (serve): console.md
  - Experiments and results: experiments.md
  - Planners: planners.md
  - Hardening: hardening.md
  - Benchmarks: benchmarks.md
  - Development: development.md
