"""``python -m swarm_bench.cli ...``: the ``swarm-bench`` console script without installing it."""

import sys

from swarm_bench.cli import main

sys.exit(main())
