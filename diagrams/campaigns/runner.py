"""Run a campaign's cases on a local process pool or a Dask cluster.

Only plain data crosses processes: a case's payload (its scenario as JSON
text and its metric list) goes to a worker, and the result (status,
metrics, error, wall time) comes back. Each worker process builds the
Drake diagram of a scenario once and reuses it for the cases that differ
only in ``random_seed`` (a context value, not a part of the diagram);
``simulate`` makes a fresh simulator and context per case, so a result is
the same whichever worker ran it, and after whatever other cases.

The parent process is the only writer of the results store; it stores
each case as it completes, so an interrupted campaign loses no finished case
and a rerun skips every stored case. It holds the store's run lock
(``diagrams.campaigns.store.RunLock``) for the whole run, so a second run on
the same store is refused before it reads or writes anything. Each result
carries the code that computed it (``source_hash``), and a resume refuses
stored cases of other code.

Local pool workers die with their parent: killed by SIGKILL, the parent
cannot shut its pool down, and without ``_die_with_parent`` each worker
(a few hundred MB with Drake) would wait forever on a queue it holds both
ends of.
"""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import json
import os
import signal
import socket
import sys
import threading
import time
import traceback
from pathlib import Path

from diagrams.campaigns.campaign import LoadedCampaign, get_metric
from diagrams.campaigns.store import ResultsStore, RunLock, code_version, source_hash
from diagrams.config.paths import parse_path

# Hash the sources now, when this process has just imported them, rather than at the first
# case: an edit made while a long campaign runs is not the code this process runs.
source_hash()

_CACHE_SIZE = 4
_local = threading.local()  # one diagram cache per worker thread (a Dask worker may run several)


def _structure_key(raw: dict) -> str:
    """The scenario without the parts that only change the context (the seed)."""
    return json.dumps({k: v for k, v in raw.items() if k != "random_seed"}, sort_keys=True)


def _built_diagram(scenario, raw: dict):
    """The built diagram for ``scenario`` from this worker's cache (built on a miss)."""
    from diagrams.build import build_diagram

    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = collections.OrderedDict()
    key = _structure_key(raw)
    if key in cache:
        cache.move_to_end(key)
        built = cache[key]
    else:
        built = cache[key] = build_diagram(scenario)
        if len(cache) > _CACHE_SIZE:
            cache.popitem(last=False)
    # The same systems with this case's scenario: make_simulator reads its seed.
    return dataclasses.replace(built, scenario=scenario)


def run_case(payload: dict) -> dict:
    """Simulate one case and return its result row (in a worker; plain data in and out).

    A case that raises returns ``status: error`` with the exception and its
    traceback's last lines instead of raising, so the campaign goes on.
    """
    from diagrams.build import simulate
    from diagrams.views.outputs import compute_metrics
    from diagrams.config.loading import scenario_from_data

    start = time.perf_counter()
    # The code of this process, which computes the case (a Dask worker's installation may
    # differ from the parent's); both are cached, so only the first case pays for them.
    result = {"case_id": payload["case_id"], "worker": f"{socket.gethostname()}:{os.getpid()}",
              "source_hash": source_hash(), "code_version": code_version()}
    try:
        raw = json.loads(payload["scenario_json"])
        scenario = scenario_from_data(raw)
        metrics = compute_metrics(simulate(scenario, built=_built_diagram(scenario, raw)))
        result |= {"status": "ok", "error": None,
                   "metrics": {m: get_metric(metrics, parse_path(m, m)) for m in payload["metrics"]}}
    except Exception as e:  # any failure of this case is its result, not the campaign's
        tail = "".join(traceback.format_exception(e)[-3:])
        result |= {"status": "error", "metrics": None, "error": f"{type(e).__name__}: {e}\n{tail}"}
    result["wall_time_s"] = time.perf_counter() - start
    return result


PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCHDOG_PERIOD_S = 1.0


def _die_with_parent(parent: int) -> None:
    """End this worker process when ``parent`` (the campaign process) dies.

    On Linux the kernel sends SIGKILL on the parent's death (``PR_SET_PDEATHSIG``; strictly,
    on the exit of the parent thread that spawned this process: the pool spawns its workers
    from ``submit`` in the thread that runs the campaign, which outlives the pool). It is
    set only now, after the spawn, so the parent may already be gone: then ``getppid`` is
    no longer ``parent`` (an orphan is adopted by init or a subreaper). Elsewhere, or if
    ``prctl`` fails, a daemon thread checks ``getppid`` every ``WATCHDOG_PERIOD_S``; it runs
    on Linux too, as it costs nothing.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(ctypes.c_int(PR_SET_PDEATHSIG), ctypes.c_ulong(signal.SIGKILL), ctypes.c_ulong(0),
                       ctypes.c_ulong(0), ctypes.c_ulong(0))
        except (OSError, AttributeError):  # no libc prctl: the watchdog alone
            pass
    if os.getppid() != parent:
        os._exit(1)

    def watchdog():
        while True:
            time.sleep(WATCHDOG_PERIOD_S)
            if os.getppid() != parent:
                os._exit(1)  # from a thread: ends the process, whatever the main thread is doing

    threading.Thread(target=watchdog, name="die-with-parent", daemon=True).start()


def _init_worker(parent: int) -> None:
    # Ctrl-C reaches the whole foreground process group; only the parent handles it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)


def local_results(payloads: list[dict], workers: int):
    """Results as they complete on ``workers`` spawned processes (1: in this process)."""
    if workers == 1:
        for p in payloads:
            yield run_case(p)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    # spawn: a fresh interpreter per worker; no Drake state is inherited by fork.
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker,
                               initargs=(os.getpid(),))
    finished = False
    try:
        futures = [pool.submit(run_case, p) for p in payloads]
        for future in as_completed(futures):
            yield future.result()
        finished = True
    finally:
        if not finished:  # interrupted: stop the cases in flight now rather than wait for them
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
        pool.shutdown(wait=finished, cancel_futures=True)


DASK_MISSING = ("the dask executor needs Dask, which is an extra of this package: "
                "pip install 'orbital-contact-observers[dask]'")


def dask_results(payloads: list[dict], address: str):
    """Results as they complete on the Dask cluster at ``address``, one task per case."""
    from distributed import Client, as_completed

    client = Client(address, timeout=60, set_as_default=False)
    try:
        futures = [client.submit(run_case, p, key=f"case-{p['case_id']}-{os.getpid()}", pure=False)
                   for p in payloads]
        for future in as_completed(futures, loop=client.loop):
            result = future.result()
            future.release()
            yield result
    finally:
        client.close()


@dataclasses.dataclass
class CampaignRun:
    """What one run of the command did."""

    total: int
    skipped: int
    ran: int
    errors: int  # cases of this run that raised
    interrupted: bool
    wall_time_s: float


def run_campaign(loaded: LoadedCampaign, out: str | Path, *, executor: str | None = None,
                 workers: int | None = None, address: str | None = None, progress: bool = True,
                 retry_errors: bool = False, keep_old_cases: bool = False) -> CampaignRun:
    """Run every case of ``loaded`` not yet in ``out/results.sqlite`` and store each as it completes.

    ``executor``, ``workers``, ``address`` override the campaign file's.
    Stored cases are skipped (and cases that raised too, unless
    ``retry_errors``). A case id hashes the scenario and the metrics, not
    the code: if stored cases of this campaign were computed by other code
    (another ``diagrams.campaigns.store.source_hash``, or none: a store of
    before the hash), ``ValueError`` names both versions, unless
    ``keep_old_cases``. Another run holding the store is ``StoreInUse`` (a
    ``ValueError``), raised before the store is read. ``KeyboardInterrupt``
    stops the run after the cases already stored; the returned
    ``CampaignRun`` says so.
    """
    from tqdm.auto import tqdm

    spec = loaded.campaign.executor
    kind = executor or spec.kind
    workers = workers or spec.workers or os.cpu_count() or 1
    address = address or spec.address
    if kind == "dask" and not address:
        raise ValueError("the dask executor needs the scheduler's address")
    if kind == "dask":
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise ValueError(DASK_MISSING)
    start = time.perf_counter()
    # The run lock first: a second run must not even read the store of a run in progress
    # (it would run that run's cases again and collide on their ids).
    with RunLock(out), ResultsStore(out) as store:
        meta = store.meta()
        if meta.get("campaign_name", loaded.campaign.name) != loaded.campaign.name:
            raise ValueError(f"{out} holds the results of campaign {meta['campaign_name']!r}, "
                             f"not {loaded.campaign.name!r}; choose another --out")
        if not keep_old_cases:  # checked before anything is written: a refused run changes nothing
            ids = {c.case_id for c in loaded.cases}
            # The source hash decides, not the readable version: two different uncommitted
            # edits share a git commit, and copies outside git have none.
            old = sorted({r["code_version"] for r in store.cases()
                          if r["case_id"] in ids and r["source_hash"] != source_hash()})
            if old:
                raise ValueError(f"{out}: stored cases of this campaign were computed by other code "
                                 f"({', '.join(old)}; this is {code_version()}): choose another --out to run "
                                 f"them again, or pass --keep-old-cases to keep them")
        store.set_meta(campaign_name=loaded.campaign.name, campaign_text=loaded.text,
                       campaign_path=str(loaded.path.resolve()) if loaded.path else "",
                       campaign_base_dir=str(loaded.base_dir))
        if retry_errors:
            store.delete_errors()
        done = store.finished_ids()
        todo = [c for c in loaded.cases if c.case_id not in done]
        by_id = {c.case_id: c for c in todo}
        label = f"{kind}:{address}" if kind == "dask" else f"local:{min(workers, max(len(todo), 1))}"
        run = store.start_run(label, len(loaded.cases), len(loaded.cases) - len(todo))
        store.record_attempts(run, by_id)
        payloads = [c.payload() for c in todo]
        if kind == "dask":
            results = dask_results(payloads, address)
        else:
            results = local_results(payloads, min(workers, max(len(todo), 1)))
        bar = tqdm(total=len(loaded.cases), initial=len(loaded.cases) - len(todo), unit="case",
                   desc=loaded.campaign.name or "campaign", disable=not progress, file=sys.stderr,
                   dynamic_ncols=True,
                   bar_format="{desc}: {n_fmt}/{total_fmt} cases |{bar}| [{elapsed} elapsed, {remaining} left, "
                              "{rate_fmt}{postfix}]")
        ran = errors = 0
        interrupted = False
        try:
            for result in results:
                store.add_case(by_id[result["case_id"]], result)
                ran += 1
                errors += result["status"] != "ok"
                bar.update(1)
                if errors:
                    bar.set_postfix(errors=errors)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            results.close()
            bar.close()
            store.finish_run(run, ran)
    return CampaignRun(total=len(loaded.cases), skipped=len(loaded.cases) - len(todo), ran=ran, errors=errors,
                       interrupted=interrupted, wall_time_s=time.perf_counter() - start)
