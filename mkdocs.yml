# The documentation site: `mkdocs build --strict` (tests/test_docs_site.py builds it in the
# test suite, so a broken link, a missing page or a bad docstring reference fails CI).
site_name: swarm-bench
site_description: GPU-fast benchmark suite for cooperative multi-agent RL under local observation and communication
docs_dir: docs
site_dir: build/docs-site
strict: true
theme:
  name: readthedocs
  navigation_depth: 3
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Install: install.md
  - Usage: usage.md
  - Tasks:
      - catmouse-continuous: tasks/catmouse-continuous.md
      - catmouse-continuous-v1 (contacts): tasks/catmouse-continuous-v1.md
      - catmouse-swarm: tasks/catmouse-swarm.md
      - catmouse-grid: tasks/catmouse-grid.md
      - lumberjacks-grid: tasks/lumberjacks-grid.md
  - Beliefs: beliefs.md
  - Rendering: rendering.md
  - Gallery: gallery.md
  - Baselines and results: baselines.md
  - Experiments: experiments.md
  - "Results: the paper's suite": results/paper.md
  - GPU jobs: gpu-jobs.md
  - Leaderboard: leaderboard.md
  - Performance: performance.md
  - Reliability: reliability.md
  - Architecture: architecture.md
  - Testing: testing.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
