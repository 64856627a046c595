"""Figures a paper can use: the paper style, sample-efficiency curves, PNG/SVG/PDF files.

- :mod:`.style`: :func:`~.style.paper_style`, :func:`~.style.save_figure` (PNG, SVG, PDF,
  deterministic bytes), :func:`~.style.human_number` tick labels (50k, 1M);
- :mod:`.curves`: :func:`~.curves.sample_efficiency_figure`, the one function behind a
  run's ``learning_curve.png``, ``swarm-bench curves`` (runs compared) and the
  experiment report's panel grids.

Matplotlib is imported on first use; no pyplot state is touched.
"""

from __future__ import annotations

from swarm_bench.figures.curves import Curve, Panel, curve_band, sample_efficiency_figure
from swarm_bench.figures.style import human_number, paper_style, save_figure

__all__ = ["Curve", "Panel", "curve_band", "sample_efficiency_figure", "human_number", "paper_style",
           "save_figure"]
