"""GPU jobs: long runs as a series of runs of at most 9 minutes on fresh machines.

Each job is one script, ``scripts/gpu/NAME.sh STATE_DIR OUT_DIR`` (docs/gpu-jobs.md): it
starts from the repository plus the state folder the previous run left, works for a time
budget, and writes the next state, a report and a summary into the output folder.
:mod:`.state` holds the state and output rules, :mod:`.experiment` the experiment jobs
(``paper``, ``flagship``, ``swarm-train``).
"""
