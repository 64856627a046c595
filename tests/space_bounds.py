"""Which tasks declare unbounded observation features, and why (shared by the checker tests).

Every task not listed here must declare finite bounds on its observation and global-state
spaces, and Gymnasium's / PettingZoo's checkers must not warn about it. A listed task's
only checker warnings may be its infinite bounds.
"""

UNBOUNDED = {
    "catmouse-continuous-v1": "contacts can push speeds past the terminal speed (preview task)",
}
