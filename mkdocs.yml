site_name: palop
site_description: Plan and act to learn object properties
repo_url: ""
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false  # no web fonts: the site reads offline
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - scripts/docs_hooks.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_submodules: true
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
not_in_nav: |
  /examples/*
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The learning domain: concepts/learning-domain.md
      - The agent: concepts/agent.md
      - Learning, G and the metrics: concepts/evaluation.md
  - Guides:
      - Bring a domain: guides/domain.md
      - Bring an environment or a detector: guides/environment.md
      - Methods and the config tree: guides/method.md
      - Experiments, locally and on Ray: guides/experiments.md
      - The embedded simulator: guides/simulator.md
      - The learned detector: guides/detector.md
      - The run viewer: guides/viewer.md
      - AI2-THOR: guides/ai2thor.md
      - A camera and a person: guides/camera.md
  - Reference:
      - Command line: reference/cli.md
      - API:
          - palop: reference/api/palop.md
          - palop.pddl: reference/api/pddl.md
          - palop.planning: reference/api/planning.md
          - palop.envs and palop.sim: reference/api/envs.md
          - palop.perception: reference/api/perception.md
          - palop.agent: reference/api/agent.md
          - palop.learn: reference/api/learn.md
          - palop.evaluate: reference/api/evaluate.md
          - palop.experiments: reference/api/experiments.md
          - palop.config and the registries: reference/api/config.md
  - Results:
      - "The test run: held-out layouts, both methods": results.md
      - "The pre-registered protocol (held-out layouts)": results/final/protocol.md
      - "Development: the ablations (40 scenes)": results/ablations.md
      - "History: the runs on scenes 25-29": results/history.md
      - Development on the validation scenes: results/development.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - Outputs: outputs.md
  - Troubleshooting: troubleshooting.md
  - Citing: citing.md
