"""Declarative experiment grids: :mod:`.spec` (the file), :mod:`.runner` (train every cell,
resumably), :mod:`.report` (tables, figures, claim verdicts). ``swarm-bench experiment``
is the command line (:mod:`swarm_bench.cli.experiment`)."""

from swarm_bench.experiments.spec import Cell, Claim, Experiment, Plan, load_plan

__all__ = ["Cell", "Claim", "Experiment", "Plan", "load_plan"]
