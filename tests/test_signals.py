"""Every process pool against the terminal's Ctrl-C and a kill -9 (nanotune.parallel.pool).

The terminal sends SIGINT to the whole process group: the command keeps what has finished, writes it
marked ``"interrupted": true`` and exits 130, and no process prints a traceback, also when the workers
are still importing. A ``kill -9`` of the command leaves no worker behind. Each test waits for a state
(workers started, a progress line), never for a time.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from .conftest import PAPER, sigint_default

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux signals")]

SMALL = ["--set", "analysis.grid.points=300"]
COMMANDS = {
    "optimize": ["optimize", str(PAPER), *SMALL, "--starts", "6", "--workers", "2", "--gradient", "fd"],
    # far more samples than run before the Ctrl-C: a piped run prints its first progress line after 10 s, and
    # 4,000 samples took 10 s in all (the run could end before the line the test waits for)
    "robust": ["robust", str(PAPER), *SMALL, "--samples", "100000", "--workers", "2", "--min-stable", "0"],
}
DOC = {"optimize": "optimize.json", "robust": "robust.json"}


def _spawned_workers(pid: int) -> list[int]:
    """The pool workers among the children of ``pid`` (not the resource tracker), from /proc."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                cmd = fh.read()
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd:
            out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _wait_for(cond, what: str, proc, limit_s: float = 240.0):
    """Poll a condition (a state, not a duration); the limit only stops a broken run from hanging the suite."""
    t0 = time.monotonic()
    while not cond():
        assert proc.poll() is None, f"the command ended before {what}"
        assert time.monotonic() - t0 < limit_s, f"never saw {what}"
        time.sleep(0.02)


def _start(args, out, tmp_path):
    err = open(tmp_path / "stderr.txt", "w")
    proc = subprocess.Popen([sys.executable, "-m", "nanotune", *args, "--out", str(out)], stdout=err,
                            stderr=subprocess.STDOUT, start_new_session=True, text=True, preexec_fn=sigint_default)
    return proc, tmp_path / "stderr.txt"


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("when", ["importing", "running"])
def test_ctrl_c_to_the_group_keeps_the_result(tmp_path, command, when):
    out = tmp_path / "o"
    proc, log = _start(COMMANDS[command], out, tmp_path)
    try:
        if when == "importing":  # as soon as both workers exist: they are still importing numpy
            _wait_for(lambda: len(_spawned_workers(proc.pid)) >= 2, "two workers", proc)
        else:  # once the workers report progress
            marker = "start 1:" if command == "optimize" else "] robust: "  # piped: a line every 10 s
            _wait_for(lambda: marker in log.read_text() and len(_spawned_workers(proc.pid)) >= 2, "progress", proc)
        workers = _spawned_workers(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal's Ctrl-C does
        rc = proc.wait(timeout=240)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = log.read_text()
    assert "Traceback" not in text, text
    assert "KeyboardInterrupt" not in text, text
    assert rc == 130, text
    if when == "importing" and not out.exists():  # nothing had finished: nothing is written
        assert "interrupted" in text
        return
    doc = json.loads((out / DOC[command]).read_text())
    assert doc["interrupted"] is True
    if command == "robust":
        assert 1 <= doc["samples"] < doc["samples_requested"] == 100000
    else:
        assert len(doc["starts"]) >= 1
    _wait_for(lambda: not any(_alive(p) for p in workers), "the workers gone", proc=_Done(), limit_s=30)


class _Done:
    """A finished process for :func:`_wait_for`."""

    def poll(self):
        return None


@pytest.mark.parametrize("command", list(COMMANDS))
def test_kill_9_leaves_no_worker(tmp_path, command):
    proc, log = _start(COMMANDS[command], tmp_path / "o", tmp_path)
    try:
        _wait_for(lambda: len(_spawned_workers(proc.pid)) >= 2, "two workers", proc)
        workers = _spawned_workers(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        _wait_for(lambda: not any(_alive(p) for p in workers), "the workers gone", proc=_Done(), limit_s=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert not (tmp_path / "o").exists()


def _square(x):
    return x * x


@pytest.mark.parametrize("how", ["in_order", "executor_map"])
def test_leaving_the_results_early_cancels_nothing_from_this_thread(monkeypatch, how):
    """An interrupted iteration must leave cancelling to the pool's thread.

    ``Executor.map`` cancels its pending futures from the caller's thread when its iterator is left; a
    ``kill`` of the workers then makes the pool's thread mark the same futures broken, and on Python 3.11
    that race printed an ``InvalidStateError`` traceback after a Ctrl-C of ``robust``. ``in_order`` makes
    no cancellation from the caller's thread (the second case documents why ``Executor.map`` is not used).
    """
    from concurrent.futures import Future

    from nanotune.parallel.pool import in_order, process_pool

    caller = threading.get_ident()
    cancelled_here = []
    real_cancel = Future.cancel

    def spy(self):
        if threading.get_ident() == caller:
            cancelled_here.append(self)
        return real_cancel(self)

    monkeypatch.setattr(Future, "cancel", spy)
    pool = process_pool(1)
    try:
        items = list(range(40))
        it = in_order(pool, _square, items) if how == "in_order" else pool.map(_square, items)
        assert next(it) == 0
        it.close()  # what a KeyboardInterrupt raised while waiting does to the iterator
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    assert (cancelled_here == []) == (how == "in_order")


def _signal_masks(_=None) -> tuple[int, int]:
    """This process' blocked and ignored signals (Linux /proc bit masks)."""
    fields = dict(line.split(":", 1) for line in open("/proc/self/status").read().splitlines() if ":" in line)
    return int(fields["SigBlk"], 16), int(fields["SigIgn"], 16)


def test_a_ctrl_c_while_a_worker_starts_is_raised_once_the_pool_has_it(monkeypatch):
    """A Ctrl-C pending while a worker starts is neither lost nor raised before the pool registers the worker.

    The worker starts with SIGINT blocked (inherited through exec), then ignores and unblocks it.
    """
    from nanotune.parallel import pool as pl

    bit = 1 << (signal.SIGINT - 1)
    start = pl._QuietProcess.start

    def start_during_a_ctrl_c(self):
        with pl.sigint_blocked():
            os.kill(os.getpid(), signal.SIGINT)  # pending here until the start's own block ends
            start(self)

    monkeypatch.setattr(pl._QuietProcess, "start", start_during_a_ctrl_c)
    # Python's own Ctrl-C handler, also where this process was started ignoring SIGINT (in the background)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    pool = pl.process_pool(1)
    try:
        with pytest.raises(KeyboardInterrupt):
            pool.submit(int)
        assert len(pool._processes) == 1  # registered before the Ctrl-C was raised
    finally:
        signal.signal(signal.SIGINT, before)
        pl.kill(pool)
        pool.shutdown(wait=True, cancel_futures=True)
    assert not _signal_masks()[0] & bit  # unblocked again here
    monkeypatch.undo()
    with pl.process_pool(1) as pool:
        blocked, ignored = pool.submit(_signal_masks).result()
    assert ignored & bit
    assert not blocked & bit
