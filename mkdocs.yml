site_name: longjump-ocp
site_description: The long-jump take-off model of Seyfarth, Blickhan & Van Leeuwen (2000) as CasADi DAEs
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
  make_notebooks.py
hooks:
  - docs/hooks/keys.py
  - docs/hooks/math.py
theme:
  name: readthedocs
  # code is highlighted when the site is built (pymdownx.highlight, pygments): no highlight.js from a CDN
  highlightjs: false
extra_css:
  - assets/pygments.css
  - assets/math.css
nav:
  - Home: index.md
  - Tutorials: tutorials.md
  - The command line: commands.md
  - What it finds: results.md
  - Studies at any scale: studies.md
  - Studies on a cluster: cluster.md
  - The model: model.md
  - Writing a config: configs.md
  - Config keys: keys.md
  - What it guarantees: guarantees.md
  - How the numbers are computed: numerics.md
  - Speed: performance.md
  - "Optimisation: where the time goes": optimisation.md
  - Collocation against grid search: peers.md
  - One design across speeds: design_across_speeds.md
  - Fitting an athlete: fitting.md
  - Exploring a take-off live: explorer.md
  - Global sensitivity: global_sensitivity.md
  - "Beyond the paper: a leg with a foot": foot.md
  - Notebooks:
      - "01 The Fig. 2 take-off": notebooks/01_fig2_takeoff.md
      - "02 Optimal technique": notebooks/02_optimal_technique.md
      - "03 Muscle design and sensitivity": notebooks/03_muscle_design_sensitivity.md
      - "04 Fit an athlete": notebooks/04_fit_an_athlete.md
      - "05 Global sensitivity": notebooks/05_global_sensitivity.md
      - "06 From a lab file to the optimum": notebooks/06_lab_file_to_optimum.md
  - Architecture: architecture.md
  - API reference:
      - Public API: api/index.md
      - Configs: api/config.md
      - Simulation and results: api/simulate.md
      - Models: api/model.md
      - Studies: api/studies.md
      - Optimisation: api/ocp.md
      - Sensitivities: api/sensitivity.md
      - Fitting an athlete: api/fit.md
      - The paper: api/paper.md
      - Figures: api/plotting.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  # the equations: found here, rendered as MathML by docs/hooks/math.py (nothing fetched, no script)
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/hooks/sphinx_roles.py:SphinxRoles
            scoped_crossrefs: true
            show_if_no_docstring: true
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
