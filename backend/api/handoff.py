"""The device sockets' own threads: a reach handed from the event loop to a thread, cheaply.

`Live.record` blocks (it waits for the group commit), so a socket hands each reach to a
thread. Through `run_in_threadpool` (anyio) that hand-off cost about 90 µs of CPU a reach (a
cancel scope, the capacity limiter, a queue with its condition, an event back); here it is
one put on a queue and one `call_soon_threadsafe` back, about a tenth of that. There are as
many threads as anyio's pool has (40): the reaches in flight at once, which share a commit.

A reach handed over runs to its end even when the socket's task is cancelled meanwhile (the
task waits for it, as `run_in_threadpool` does): what the reach stored is always answered
or resent, never half done.
"""

import asyncio
import contextlib
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")
THREADS = 40


class Handoff:
    def __init__(self, loop: asyncio.AbstractEventLoop, threads: int = THREADS) -> None:
        self._loop = loop
        self._jobs: queue.SimpleQueue[tuple[asyncio.Future[Any], Callable[[], Any]] | None]
        self._jobs = queue.SimpleQueue()
        self._threads = [
            threading.Thread(target=self._work, name=f"reach-{k}", daemon=True)
            for k in range(threads)
        ]
        for thread in self._threads:
            thread.start()

    async def run(self, job: Callable[[], T]) -> T:
        """`job()` in one of the threads (call on the event loop)."""
        done: asyncio.Future[T] = self._loop.create_future()
        self._jobs.put((done, job))
        try:
            return await asyncio.shield(done)
        except asyncio.CancelledError:
            with contextlib.suppress(BaseException):
                await done  # the reach runs to its end before the task ends
            raise

    def stop(self, timeout_s: float = 10.0) -> None:
        """End the threads once the jobs handed over are done (at shutdown), waiting at most
        `timeout_s` for all of them together (they are daemons: one stuck ends with us)."""
        for _ in self._threads:
            self._jobs.put(None)
        deadline = time.monotonic() + timeout_s
        for thread in self._threads:
            thread.join(timeout=max(0.0, deadline - time.monotonic()))

    def _work(self) -> None:
        while (handed := self._jobs.get()) is not None:
            self._run(*handed)
            del handed  # an idle thread keeps nothing of its last reach

    def _run(self, done: asyncio.Future[Any], job: Callable[[], Any]) -> None:
        try:
            result = job()
        except BaseException as error:  # raised again in the caller
            self._reply(done, None, error)
        else:
            self._reply(done, result, None)

    def _reply(self, done: asyncio.Future[Any], result: Any, error: BaseException | None) -> None:
        with contextlib.suppress(RuntimeError):  # the loop closed meanwhile: nobody waits
            self._loop.call_soon_threadsafe(_settle, done, result, error)


def _settle(done: asyncio.Future[Any], result: Any, error: BaseException | None) -> None:
    if done.done():
        return
    if error is not None:
        done.set_exception(error)
    else:
        done.set_result(result)
