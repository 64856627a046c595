"""Benchmark harnesses, apart from the library: each measures the library and imports nothing
from a command module, and nothing in the library imports them.

- :mod:`~swarm_bench.benchmarks.throughput`: env-steps/s of any task per batch size (``swarm-bench bench``);
- :mod:`~swarm_bench.benchmarks.adapters`: the PettingZoo / Gymnasium adapters next to the functional API;
- :mod:`~swarm_bench.benchmarks.bench_vs_mpe`: catmouse-continuous-v0 against JaxMARL's MPE ``simple_tag``,
  and v0's per-stage profile;
- :mod:`~swarm_bench.benchmarks.bench_v1`: the GPU measurements of catmouse-continuous-v1;
- :mod:`~swarm_bench.benchmarks.trainer`: training throughput (compile time, steady rate, phases);
- :mod:`~swarm_bench.benchmarks.belief_quality`: belief calibration and error, comm on and off.

The scripts run as modules, e.g. ``python -m swarm_bench.benchmarks.bench_vs_mpe --out results.json``.
"""
