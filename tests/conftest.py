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


#: Rough seconds of the Snakemake tests on a quiet machine (only their order depends on these;
#: a test not named here counts 2): the heaviest start first, spread over the workers.
WORKFLOW_SECONDS = {
    "test_jobs_run_as_submitted_processes": 20, "test_a_users_export_replaces_the_flow_source": 14,
    "test_openfoam_flow_source_through_the_workflow": 12,
    "test_static_scenario_end_to_end_and_byte_identical": 16,     # with the shared clean run
    "test_interrupted_run_leaves_nothing_trusted_and_the_rerun_completes": 9,
    "test_kill_remove_snakemake_metadata_and_rerun": 7,
    "test_an_export_that_misses_the_window_is_one_line": 5,
    "test_the_crosscheck_never_reruns_openfoam_over_the_committed_references": 4,
    "test_a_yaml_typed_config_override_is_accepted": 4,
}
#: session fixtures built once by the first test that asks (tests/test_workflow.shared_run):
#: the tests taking one run on one worker, so that no worker waits for the other's build
#: (fluent_run takes fluent_export: its tests and the export's other user are one group)
SHARED_RUNS = ("clean_kill_run", "fluent_export")


def _workflow_groups(items):
    """The Snakemake tests in groups that share a run, heaviest first: [(seconds, [items])]."""
    groups = {}
    for item in items:
        shared = [name for name in SHARED_RUNS if name in item.fixturenames]
        key = shared[0] if shared else item.nodeid
        groups.setdefault(key, []).append(item)
    weighted = [(sum(WORKFLOW_SECONDS.get(it.originalname, 2) for it in group), group)
                for group in groups.values()]
    return sorted(weighted, key=lambda pair: -pair[0])      # stable: ties keep file order


def pytest_collection_modifyitems(config, items):
    """In an xdist worker, order the tests into one block per worker (worksteal hands each of
    W workers a contiguous W-th of the list first and steals from the end of a queue): each
    block starts with tests that run no kernel (a worker whose share begins with kernel tests
    only waits for the warm-up, about 30 s on a fresh clone), then its Snakemake tests
    (heaviest first, groups sharing a run kept together, balanced between blocks by
    `WORKFLOW_SECONDS`), then the other kernel tests, which a worker that runs dry steals.
    Order within each group is kept; every worker sorts alike."""
    workers = int(getattr(config, "workerinput", {}).get("workercount", 1))
    if workers < 2:
        return
    free = [it for it in items if not _may_run_kernels(it.module)]
    kernel = [it for it in items if _may_run_kernels(it.module)]
    heavy = [it for it in kernel if it.get_closest_marker("workflow")]
    light = [it for it in kernel if not it.get_closest_marker("workflow")]

    def share(group, k):
        return group[len(group) * k // workers:len(group) * (k + 1) // workers]

    load, heavy_of = [0] * workers, [[] for _ in range(workers)]
    for seconds, group in _workflow_groups(heavy):
        k = load.index(min(load))
        load[k] += seconds
        heavy_of[k] += group
    blocks, rest, left = [], list(light), len(items)
    for k in range(workers):
        size = left // (workers - k)       # how xdist splits the list among idle workers
        block = share(free, k) + heavy_of[k]
        take = max(0, size - len(block)) if k < workers - 1 else len(rest)
        blocks += block + rest[:take]
        rest, left = rest[take:], left - size
    items[:] = blocks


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
