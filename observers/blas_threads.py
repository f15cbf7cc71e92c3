"""The BLAS on one thread while a function runs: for code of many small matrix products.

numpy's OpenBLAS splits a matrix product of a few thousand rows (the model margins' 16384-sample
products in ``observers.contacts.isolation``, the pair fit's) over every core, and on 2 cores
the helper thread's start-up and spinning cost as much CPU as the product: an isolation update
took 3.4-4.0 ms of CPU where one thread takes 1.7-2.0 ms, in the same wall time, and in a
campaign's process pool each worker's helper threads compete with the other workers. The
products' values do not depend on the number of threads (OpenBLAS splits the output, not the
sums).

``one_blas_thread`` limits every loaded BLAS to one thread for the call (``threadpoolctl``; the
libraries are found once, at the first call) and restores it after. The limit is process-wide: two
threads of a user's that isolate at once may see each other's limit lifted early (a matter of
speed only).
"""

from __future__ import annotations

import functools

_controller = None


def one_blas_thread(function):
    """``function`` run with the BLAS libraries on one thread (about 8 us a call)."""

    @functools.wraps(function)
    def limited(*args, **kwargs):
        global _controller
        if _controller is None:
            from threadpoolctl import ThreadpoolController

            _controller = ThreadpoolController()
        with _controller.limit(limits=1, user_api="blas"):
            return function(*args, **kwargs)

    return limited
