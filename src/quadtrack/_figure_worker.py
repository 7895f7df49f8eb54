"""A run's figures drawn by a process forked before the run: matplotlib is imported there
while the run compiles and flies, off this process's path.

Importing matplotlib and the plotting module takes ≈ 0.5 s, and a figure's first text
loads the font: time a command that draws figures otherwise spends after its run, on one
core, while the second core waits. :func:`start` forks a worker that does that once the
second core is free (:meth:`FigureWorker.go`: on a first run, when the compile's helper
process is done, :func:`quadtrack._prefetch.when_free`; at once on a cached run) or its job
arrives; :meth:`FigureWorker.draw` sends it the finished result, and the
worker builds the figures and saves them (:func:`quadtrack.plots.save_all`: on two cores),
then answers with the file names. The figures are those :func:`outputs.run_figure_set`
makes in this process, byte for byte.

Nothing depends on the worker: where it cannot start (no ``fork``, one CPU, other Python
threads or numba's threads running, ``QUADTRACK_FIGURE_WORKER=0``) or fails (it died, it
raised), the caller draws the figures itself, as before. The worker ignores Ctrl-C (an
interrupted run's figures are still drawn: the CLI writes what finished) and exits when
this process closes its pipe, whatever happens here.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
from pathlib import Path

_LEN = struct.Struct("<Q")
_GO = "go"  #: the word that starts the worker's imports before its job


def _enabled() -> bool:
    from ._threads import may_fork, switched_off

    return not switched_off("QUADTRACK_FIGURE_WORKER") and may_fork()


def _send(fd: int, obj: object) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_LEN.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _read_exact(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            return None  # the other side closed its end
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _receive(fd: int) -> object | None:
    head = _read_exact(fd, _LEN.size)
    if head is None:
        return None
    body = _read_exact(fd, _LEN.unpack(head)[0])
    return None if body is None else pickle.loads(body)


def _warm_up() -> None:
    """Import the plotting module and what a run's figures load on first use (Agg, the
    3-D axes, the font); drawing is left to the job (a warm-up draw outlasts a warm run)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import mpl_toolkits.mplot3d  # noqa: F401
    from matplotlib import font_manager

    from . import plots  # noqa: F401

    font_manager.findfont(font_manager.FontProperties())


def _serve(jobs: int, replies: int) -> int:
    """The worker: wait for the word "go" or the job, warm up, take the job (result,
    directory), draw it, answer."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    job = _receive(jobs)
    try:
        _warm_up()
    except Exception:  # the job will fail the same way and say so; the caller draws
        pass
    if job == _GO:
        job = _receive(jobs)
    if not isinstance(job, tuple) or len(job) != 2:
        return 0  # the caller closed the pipe: no figures wanted
    result, directory = job
    try:
        from .outputs import run_figure_set
        from .plots import save_all

        figs = run_figure_set(result)
        save_all([(fig, Path(directory) / f"{key}.png") for key, fig in figs.items()])
        _send(replies, ("ok", [f"{key}.png" for key in figs]))
    except BaseException as exc:  # said to the caller, which draws the figures itself
        _send(replies, ("failed", repr(exc)))
    return 0


class FigureWorker:
    """The parent's handle on a forked figure worker (:func:`start`)."""

    def __init__(self, pid: int, jobs: int, replies: int) -> None:
        self.pid, self._jobs, self._replies = pid, jobs, replies
        self._went = False

    def go(self) -> None:
        """Let the worker import now (the second core is free: :func:`quadtrack._prefetch.
        when_free`); without it, it imports when its job arrives."""
        if self.pid > 0 and not self._went:
            self._went = True
            try:
                _send(self._jobs, _GO)
            except OSError:  # it died: draw() finds out and leaves the figures to the caller
                pass

    def draw(self, result, directory: str | Path) -> list[str] | None:
        """The figures of ``result`` saved into ``directory`` by the worker; their file
        names, or None if the worker failed (nothing half-written: each PNG is saved
        atomically, and the caller then saves them all itself)."""
        if self.pid <= 0:
            return None
        try:
            _send(self._jobs, (result, str(directory)))
            reply = _receive(self._replies)
        except OSError:
            reply = None
        self.close()
        if isinstance(reply, tuple) and reply[0] == "ok":
            return list(reply[1])
        return None

    def close(self) -> None:
        """End the worker (it exits when its job pipe closes) and reap it."""
        if self.pid <= 0:
            return
        for fd in (self._jobs, self._replies):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass
        self.pid = 0

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start() -> FigureWorker:
    """Fork a figure worker; where one cannot run (see the module docstring), a handle
    without a worker, whose :meth:`~FigureWorker.draw` leaves the figures to the caller."""
    if not _enabled():
        return FigureWorker(0, -1, -1)
    from ._threads import fork_child

    job_r, job_w = os.pipe()
    reply_r, reply_w = os.pipe()

    def worker() -> int:  # serve one job, then leave at once
        os.close(job_w)
        os.close(reply_r)
        return _serve(job_r, reply_w)

    pid = fork_child(worker)
    os.close(job_r)
    os.close(reply_w)
    return FigureWorker(pid, job_w, reply_r)
