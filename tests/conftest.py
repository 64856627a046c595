"""Test-suite settings: CPU only, no GPU preallocation, deterministic matmuls."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import jax  # noqa: E402

import swarm_bench  # noqa: E402,F401  (applies the XLA CPU workaround before JAX starts a backend)

jax.config.update("jax_default_matmul_precision", "highest")
