"""Where the points of a sweep run: in this process, on a local process pool, or on dask.

:func:`execute` yields the results of independent tasks as they complete. It is a
generator; close it (``contextlib.closing``) when the consumer stops early, so that
the tasks not yet started are cancelled: an interrupted sweep leaves no work queued on
a pool or on the workers of a dask cluster.

Dask (``dask.distributed``, the optional extra ``shell-adhesion[dask]``) either starts
a local cluster or connects to a running scheduler. A scheduler address is checked
before anything is submitted: a malformed address, or a scheduler that does not answer
within ``timeout`` seconds (default :data:`DEFAULT_SCHEDULER_TIMEOUT`), is a
:class:`~adhesion_common.errors.ParameterError` with one line, not a traceback.
"""
from __future__ import annotations

import asyncio
import gc
import math
import os
import socket
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, ThreadPoolExecutor, wait
from typing import Any, Callable, Iterator, Sequence

from adhesion_common.errors import ParameterError

EXECUTORS = ("serial", "process", "dask")
#: seconds to wait for a dask scheduler to answer (``--scheduler-timeout``)
DEFAULT_SCHEDULER_TIMEOUT = 10.0

#: address schemes of dask.distributed's communication backends
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")

Task = tuple[Callable[..., Any], tuple]


def resolve_executor(executor: str | None, scheduler: str | None) -> str:
    """The executor to use: a scheduler address implies ``"dask"``.

    Raises
    ------
    ParameterError
        For an unknown executor, or a scheduler given with another executor.
    """
    if executor is None:
        return "dask" if scheduler is not None else "process"
    if executor not in EXECUTORS:
        raise ParameterError(f"executor must be one of {', '.join(EXECUTORS)}; got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise ParameterError(f"scheduler is a dask address: it needs executor dask, not {executor!r}")
    return executor


def check_timeout(timeout: float) -> float:
    """A scheduler timeout in seconds: a finite number > 0."""
    try:
        t = float(timeout)
    except (TypeError, ValueError):
        t = math.nan
    if isinstance(timeout, bool) or not (math.isfinite(t) and t > 0):
        raise ParameterError(f"scheduler timeout must be a number of seconds > 0, got {timeout!r}")
    return t


def check_scheduler_address(address: str) -> tuple[str, str, int | None]:
    """Parse a dask scheduler address (``tcp://HOST:PORT``, ``HOST:PORT``, ``tls://...``).

    Returns
    -------
    scheme, host, port
        ``port`` is None for schemes without one (e.g. ``inproc``).

    Raises
    ------
    ParameterError
        If the address cannot be a scheduler's.
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    bad = f"scheduler address {address!r} is malformed (expected tcp://HOST:PORT with PORT 1..65535)"
    if not isinstance(address, str) or not address.strip():
        raise ParameterError(bad)
    try:
        scheme, loc = parse_address(address.strip())
        if scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r} (known: {', '.join(SCHEMES)})")
        if scheme == "inproc":
            return scheme, loc, None
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f"{bad}: {str(exc).splitlines()[0]}") from None
    if not host or port is None or not 1 <= int(port) <= 65535:
        raise ParameterError(bad)
    return scheme, host, int(port)


def _require_dask():
    try:
        import dask.distributed
    except ImportError:
        raise ParameterError("executor 'dask' needs dask.distributed: pip install 'shell-adhesion[dask]'") from None
    return dask.distributed


def probe_scheduler(scheduler: str, timeout: float = DEFAULT_SCHEDULER_TIMEOUT) -> float:
    """Check, before any output is written, that dask is installed, that ``scheduler`` is
    a well-formed address and that a dask scheduler answers an identity request there
    within ``timeout`` seconds. Returns the validated timeout (s).

    Raises
    ------
    ParameterError
        One line naming the address and the timeout.
    """
    from distributed.comm import connect

    _require_dask()
    timeout = check_timeout(timeout)
    _, host, port = check_scheduler_address(scheduler)
    address = scheduler.strip()
    if port is not None:
        # a plain TCP connect first: it honours the timeout exactly and names the cause
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            raise ParameterError(f"no dask scheduler reachable at {address!r} within {timeout:g} s "
                                 f"({exc.strerror or type(exc).__name__})") from None

    async def identity() -> dict:
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    # the hard deadline: a peer that accepts the connection but never answers (a hung
    # scheduler, another service) would otherwise block the Client's handshake for good
    try:
        with ThreadPoolExecutor(1) as thread:  # its own event loop, also under a running one (Jupyter)
            reply = thread.submit(asyncio.run, asyncio.wait_for(identity(), timeout)).result()
    except Exception as exc:  # noqa: BLE001 - every failure of the handshake is the same refusal
        cause = "no answer" if isinstance(exc, TimeoutError) else (str(exc).splitlines() or [""])[0][:120]
        raise ParameterError(f"no dask scheduler answered at {address!r} within {timeout:g} s "
                             f"({cause or type(exc).__name__})") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ParameterError(f"{address!r} answered, but not as a dask scheduler")
    return timeout


def connect_dask(scheduler: str | None, workers: int | None = None,
                 timeout: float = DEFAULT_SCHEDULER_TIMEOUT):
    """A ``dask.distributed.Client``: to ``scheduler``, or to a new local cluster.

    Parameters
    ----------
    scheduler : str or None
        Scheduler address; None starts a local cluster of ``workers`` single-threaded
        processes (default: one per core).
    workers : int, optional
    timeout : float
        Seconds to wait for the scheduler (s).

    Raises
    ------
    ParameterError
        dask missing, address malformed, nothing answering within ``timeout``, or a
        peer that is not a dask scheduler.
    """
    Client = _require_dask().Client
    if scheduler is None:
        return Client(n_workers=workers or os.cpu_count(), threads_per_worker=1)
    timeout = probe_scheduler(scheduler, timeout)
    # a failed Client reports again from its __del__; keep that off the user's terminal
    hook, sys.unraisablehook = sys.unraisablehook, lambda _u: None
    message = None
    try:
        client = Client(scheduler.strip(), timeout=timeout)
    except Exception as exc:  # noqa: BLE001 - any failure of the handshake is the same refusal
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        client = None
        del exc
    finally:
        gc.collect()
        sys.unraisablehook = hook
    if client is None:
        raise ParameterError(f"no dask scheduler answered at {scheduler!r} within {timeout:g} s ({message})")
    return client


def execute(tasks: Sequence[Task], executor: str = "process", workers: int | None = None,
            scheduler: str | None = None, timeout: float = DEFAULT_SCHEDULER_TIMEOUT) -> Iterator[Any]:
    """Yield the results of ``tasks`` (function, args) as they complete.

    Parameters
    ----------
    tasks : sequence of (callable, tuple)
        Independent tasks; with ``process`` and ``dask`` the callables must be picklable.
    executor : {"serial", "process", "dask"}
    workers : int, optional
        Local processes (default: one per core).
    scheduler : str, optional
        Dask scheduler address (``executor="dask"``).
    timeout : float
        Seconds to wait for the scheduler (s).

    Notes
    -----
    When the generator is closed early (the consumer stops, or KeyboardInterrupt), the
    tasks not yet finished are cancelled: pool futures that have not started, and every
    dask future (the scheduler then releases them; a task already running on a worker
    finishes but its result is dropped).
    """
    if not tasks:
        return
    if executor == "serial" or (executor == "process" and (workers or os.cpu_count() or 1) == 1):
        for f, args in tasks:
            yield f(*args)
        return
    if executor == "process":
        with ProcessPoolExecutor(max_workers=workers) as pool:
            pending = {pool.submit(f, *args) for f, args in tasks}
            try:
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        yield fut.result()
            finally:
                for fut in pending:
                    fut.cancel()
        return
    if executor != "dask":
        raise ParameterError(f"executor must be one of {', '.join(EXECUTORS)}; got {executor!r}")
    from dask.distributed import as_completed

    client = connect_dask(scheduler, workers, timeout)
    futures: list = []
    try:
        futures = [client.submit(f, *args, pure=False) for f, args in tasks]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        unfinished = [f for f in futures if not f.done()]
        if unfinished:
            client.cancel(unfinished)
        client.close()
