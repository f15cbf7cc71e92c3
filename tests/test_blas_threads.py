"""``observers.blas_threads``: the isolation's calls run with the BLAS on one thread, and leave it as it was."""

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from observers.blas_threads import one_blas_thread


def _blas_threads() -> list:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_a_limited_call_runs_on_one_blas_thread_and_restores_it():
    np.ones((2, 2)) @ np.ones((2, 2))  # numpy's BLAS loaded
    seen = []

    @one_blas_thread
    def product(a, b):
        seen.append(_blas_threads())
        return a @ b

    with threadpool_limits(limits=2, user_api="blas"):
        assert _blas_threads() and all(n == 2 for n in _blas_threads())
        a = np.random.default_rng(0).standard_normal((4096, 10))
        out = product(a, a.T[:, :3])
        assert all(n == 2 for n in _blas_threads())  # restored
    assert seen and all(n == 1 for n in seen[0])
    # the same product on two threads: OpenBLAS splits the output, not the sums
    with threadpool_limits(limits=2, user_api="blas"):
        np.testing.assert_array_equal(out, a @ a.T[:, :3])
    assert product.__name__ == "product"


def test_an_isolation_update_runs_on_one_blas_thread(monkeypatch):
    from diagrams.campaigns.surface_contacts import study_locator
    import observers.contacts.isolation as isolation
    from observers.dynamics import contact_map

    locator = study_locator("paper_robot")
    q = np.radians([0, 40, 0, 110, 0, 45, 0])
    residuals = contact_map(locator.dynamics, q, locator.bodies[4], np.zeros(3), "centroid_joints") @ \
        np.r_[1.0, 2.0, 3.0, 0.0, 0.0, 0.0]
    seen = {}

    def spy(*args, **kwargs):  # the contact maps, in the locator's every entry point
        seen.setdefault(caller, []).append(_blas_threads())
        return contact_map(*args, **kwargs)

    monkeypatch.setattr(isolation, "contact_map", spy)
    with threadpool_limits(limits=2, user_api="blas"):
        caller = "isolate"
        locator.isolate(residuals, q)
        caller = "contact_forces"
        locator.contact_forces(residuals, q, [isolation.KnownContact(4, np.zeros(3))])
        assert all(n == 2 for n in _blas_threads())
    assert set(seen) == {"isolate", "contact_forces"}
    assert all(n == 1 for calls in seen.values() for threads in calls for n in threads)
