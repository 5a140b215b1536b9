"""One BLAS thread per process, unless the operator chose otherwise.

OpenBLAS starts one thread per core by default, and its threads spin while they wait: numpy's
products of many short rows (a window's (N, 3) rays @ (3, 3) rotation in the grid core) then cost
over ten times the CPU of one thread (measured on 2 cores: 143 ms of CPU per 3-seed suggestion
with them, 62 ms without). A pickgrid server's parallelism is its requests and its grid worker
processes, so each process gets one BLAS thread. The variables are read when numpy first loads:
set them before that (`pickgrid.cli.main`), or in the environment a spawned worker inherits
(`pickgrid.api.compute`). This module imports nothing heavy.
"""

from __future__ import annotations

from collections.abc import MutableMapping

BLAS_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def limit_blas_threads(environ: MutableMapping[str, str]) -> None:
    """BLAS_THREAD_ENV in `environ` where the operator set none."""
    for name, value in BLAS_THREAD_ENV.items():
        environ.setdefault(name, value)
