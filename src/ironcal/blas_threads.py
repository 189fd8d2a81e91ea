"""How many threads the BLAS under numpy may start, decided for the ``ironcal`` process before numpy loads.

OpenBLAS (numpy's and scipy's wheels) starts one thread per core and has them spin-wait between
calls. ironcal's linear algebra is on small matrices — (8192, 10) chunks, 3×3 maps, 10×10 solves — where
the threads cost more than they save: on the project's 2-core machine the paper's fit of 10⁶ samples
took 3.5 s of CPU with the default threads and 1.6 s with one, for the same wall time or less
(``docs/benchmarks.md``). So the command line runs its BLAS on one thread unless the user has said
otherwise: any of the variables in :data:`USER_SETTINGS` set (to anything) is left as it is and nothing
is added. The library (``import ironcal``) never changes the environment; only :func:`ironcal.cli.main`
calls :func:`limit` and only while numpy is not yet imported (afterwards the setting would not apply).
"""

import os
import sys
from collections.abc import MutableMapping

#: Variables through which a user chooses BLAS threads; if any is set, ironcal sets none.
USER_SETTINGS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "GOTO_NUM_THREADS", "BLIS_NUM_THREADS")
#: What ironcal sets otherwise: one thread for OpenBLAS, MKL and BLIS.
DEFAULTS = {"OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "BLIS_NUM_THREADS": "1"}


def limit(environ: MutableMapping[str, str] | None = None) -> bool:
    """Set :data:`DEFAULTS` in ``environ`` (default ``os.environ``) when numpy is not loaded yet and the
    user set none of :data:`USER_SETTINGS`; True when it did."""
    environ = os.environ if environ is None else environ
    if "numpy" in sys.modules or any(name in environ for name in USER_SETTINGS):
        return False
    environ.update(DEFAULTS)
    return True
