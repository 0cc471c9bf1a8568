# The documentation site: `pip install -e ".[docs]"`, then
#   mkdocs serve                      # live preview on http://127.0.0.1:8000
#   mkdocs build --strict -d site     # what CI runs: every warning is an error
# Pages are docs/*.md; the API reference is generated from the docstrings (mkdocstrings, static
# analysis: nothing is imported), the CLI reference from training.cli.main.build_parser() and
# the numbers quoted as {{ results("FILE.json", "key.path", ".2f") }} from benchmarks/results/
# (docs/hooks/).
site_name: mas-envs
site_description: >-
  Leader-follower multi-agent control under actuator faults and deception attacks:
  PettingZoo / Gymnasium environments, the paper's adaptive fuzzy controller as baselines,
  Stable-Baselines3 training.
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

# the hook and extension sources live next to the pages they render, but are not pages
exclude_docs: |
  hooks/

# the figure folders' generated tables (results.md, aggregate.md, summary.md) are linked from
# the result pages, not listed in the navigation
not_in_nav: |
  figures/

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: info

# `mkdocs serve` rebuilds when the docstrings or the results the pages quote change
watch:
  - mas_envs
  - controllers
  - training
  - benchmarks/results

hooks:
  - docs/hooks/nav.py
  - docs/hooks/results.py
  - docs/hooks/cli_reference.py
  - docs/hooks/changelog.py

markdown_extensions:
  - admonition
  - tables
  - attr_list
  - md_in_html
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - autorefs:
      link_titles: external
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # the docstrings are prose with Sphinx roles (:func:`x`), no Args/Returns sections;
            # docs/hooks/griffe_roles.py turns the roles into cross-references
            docstring_style: sphinx
            extensions:
              - docs/hooks/griffe_roles.py
            show_source: false
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            docstring_section_style: list

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - PettingZoo parallel env: environments/parallel.md
      - Gymnasium env: environments/gymnasium.md
      - Gymnasium vector env: environments/vector.md
      - Batched core: environments/batched-core.md
      - SB3, TorchRL, BenchMARL: environments/integrations.md
      - Adversary and game envs: environments/adversary.md
  - Model: model.md
  - Benchmark:
      - Protocol: benchmark.md
      - Leaderboard: leaderboard.md
  - Results:
      - Learned vs analytic: experiments.md
      - Robustness maps: robustness.md
      - Adversarial robustness: adversary.md
      - Reproducing the paper: reproduction.md
      - Integration accuracy: accuracy.md
      - SAC and TD3: offpolicy.md
      - Performance: performance.md
      # filled with every docs/negative-results/*.md by docs/hooks/nav.py
      - Negative results: []
  - Design choices: design-choices.md
  - API reference:
      - api/index.md
      - mas_envs: api/mas_envs.md
      - Environments: api/envs.md
      - Batched core: api/batched.md
      - Adversary game: api/adversary.md
      - Scenario: api/scenario.md
      - Controllers: api/controllers.md
      - Training: api/training.md
      - Evaluation: api/evaluation.md
      - Integrations: api/integrations.md
  - CLI reference: cli.md
  - Changelog: changelog.md
