"""swarm_bench.benchmarks.belief_quality: the belief metrics averaged over whole episodes."""

from __future__ import annotations

from swarm_bench.benchmarks.belief_quality import belief_quality


def test_communication_sharpens_the_grid_belief_on_the_same_trajectories():
    # The greedy chase never reads the belief, and the communication radius only changes
    # what beliefs merge, so both settings see the same episodes (equal agent-steps) and
    # the comparison is paired: merged evidence must lower the error and the NLL.
    on = belief_quality("lumberjacks-grid", None, "greedy", episodes=8)
    off = belief_quality("lumberjacks-grid", -1.0, "greedy", episodes=8)
    assert on["agent_steps"] == off["agent_steps"] > 0
    assert on["error"] < 0.9 * off["error"] and on["nll"] < off["nll"]
    for q in (on, off):
        assert 0.0 <= q["calibration"] <= 1.0
