"""Session set-up shared by the test modules.

The numba kernels of `planning.kernels` compile into their on-disk cache once, in one
process (tests/warm_kernels.py) started before the xdist workers: on a fresh clone both workers
and every Snakemake job of the workflow tests would otherwise compile the same kernels at the
same time. The workers collect while it runs, start with tests that run no kernel, and wait
for it before their first test that may run one.
"""

import fcntl
import os
import subprocess
import sys
import tempfile
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK_ENV = "PIERPATH_TEST_WARMUP_LOCK"
_warmup = {}


def pytest_configure(config):
    if hasattr(config, "workerinput") or config.option.collectonly:
        return      # an xdist worker: the controller started the warm-up (LOCK_ENV is set)
    fd, lock = tempfile.mkstemp(prefix="pierpath-warmup-", suffix=".lock")
    fcntl.flock(fd, fcntl.LOCK_EX)      # held by the warm-up process until it exits
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    _warmup["proc"] = subprocess.Popen(
        [sys.executable, "-c", "from tests.warm_kernels import main; main(2); main(3)"],
        cwd=ROOT, env=env, pass_fds=(fd,), stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    os.close(fd)
    os.environ[LOCK_ENV] = lock
    _warmup["lock"] = lock


def pytest_unconfigure(config):
    proc = _warmup.pop("proc", None)
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()
    lock = _warmup.pop("lock", None)
    if lock:
        Path(lock).unlink(missing_ok=True)


def _may_run_kernels(module) -> bool:
    """Whether a test module plans paths, in process or in a subprocess (CLI, Snakemake):
    it imports planning, pierpath.app, subprocess or the workflow tests' helpers."""
    for value in vars(module).values():
        name = value.__name__ if isinstance(value, types.ModuleType) else \
            getattr(value, "__module__", None) or ""
        if name.split(".")[0] in ("planning", "subprocess") or name.startswith(
                ("pierpath.app", "tests.test_workflow")):
            return True
    return False


def pytest_collection_modifyitems(config, items):
    """In an xdist worker, order the tests so that each worker's first share starts with tests
    that run no kernel: worksteal hands each of W workers a contiguous W-th of the list first,
    and a worker whose share begins with kernel tests only waits for the warm-up (about 30 s
    on a fresh clone). Order within each group is kept; every worker sorts alike."""
    workers = int(getattr(config, "workerinput", {}).get("workercount", 1))
    if workers < 2:
        return
    free = [it for it in items if not _may_run_kernels(it.module)]
    kernel = [it for it in items if _may_run_kernels(it.module)]

    def share(group, k):
        return group[len(group) * k // workers:len(group) * (k + 1) // workers]

    items[:] = [it for k in range(workers) for it in share(free, k) + share(kernel, k)]


def pytest_runtest_setup(item):
    """Before the first test that may run a kernel, wait until the warm-up has filled the
    cache (it holds the lock until then); the other tests (flow solvers, readers) go ahead."""
    lock = os.environ.get(LOCK_ENV)
    if _warmup.get("waited") or not lock or not _may_run_kernels(item.module):
        return
    if Path(lock).exists():
        with open(lock) as handle:
            fcntl.flock(handle, fcntl.LOCK_SH)
    _warmup["waited"] = True
