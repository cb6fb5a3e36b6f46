site_name: drake_teleop
site_description: Motion mappings for continuous bilateral teleoperation, on Drake (Gao et al., RA-L 2021).
docs_dir: docs
# mkdocs build --strict runs in the test suite (tests/test_docs.py): a broken link, a
# missing page or a reference that does not resolve fails it.
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Manual:
      - Set-up and tests: setup.md
      - Commands: commands.md
      - Mappings: mappings.md
      - The bilateral diagram: diagram.md
      - Tasks and scenes: tasks.md
      - Robots: robots.md
      - Real robots over LCM: hardware.md
      - Link and safety: link.md
      - Drive it yourself: interactive.md
      - Studies at scale: sweep.md
      - Recording datasets: recording.md
      - Transporting demonstrations: transport.md
      - Configuration: configuration.md
      - Package layout: layout.md
  - Reports:
      - Benchmarks: benchmarks.md
      - Fidelity: reports/FIDELITY.md
      - Deviations: reports/DEVIATIONS.md
      - Reliability: reports/RELIABILITY.md
  - API reference:
      - drake_teleop.common: api/common.md
      - drake_teleop.mappings: api/mappings.md
      - drake_teleop.robots: api/robots.md
      - drake_teleop.control: api/control.md
      - drake_teleop.world: api/world.md
      - drake_teleop.operators: api/operators.md
      - drake_teleop.link: api/link.md
      - drake_teleop.refit: api/refit.md
      - drake_teleop.hardware: api/hardware.md
      - drake_teleop.teleop: api/teleop.md
      - drake_teleop.recording: api/recording.md
      - drake_teleop.tasks.schema: api/tasks_schema.md
      - drake_teleop.tasks.pick: api/tasks_pick.md
      - drake_teleop.tasks.valve: api/tasks_valve.md
      - drake_teleop.tasks.toy2d: api/tasks_toy2d.md
      - drake_teleop.studies: api/studies.md
      - drake_teleop.interactive: api/interactive.md
      - drake_teleop.sweep: api/sweep.md
      - drake_teleop.cli: api/cli.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  # docs/benchmarks.md includes BENCHMARKS.md from the repository root, which stays there
  # for readers of the repository.
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            # Our docstrings document parameters in groups ("local, remote: ...") and give
            # their types in the signature only.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_submodules: true
            members_order: source
            filters: ["!^_"]
            show_source: false
            show_root_heading: false
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
