"""The swarm-bench leaderboard: boards, submissions, validation, verification, the site.

- :mod:`.board`: board TOML files (``leaderboard/boards/<name>.toml``), :func:`load_board`;
- :mod:`.schema`: the JSON Schema of ``submission.json`` (``docs/submission.schema.json``);
- :mod:`.validate`: :func:`validate_submission` lists every problem of a submission folder;
- :mod:`.params_io`: policy parameters as safetensors (``save_params`` / ``load_params``);
- :mod:`.submit`: write a submission from finished ``swarm-bench train`` run directories;
- :mod:`.verify`: re-evaluate a submission's parameters (public and held-out keys);
- :mod:`.build`: score the submissions of a board and write the site.

The command line over them is :mod:`swarm_bench.cli.leaderboard`
(``swarm-bench leaderboard {validate,submit,verify,build}``).

Submodules are imported on use, so importing this package is cheap (no JAX).
"""
