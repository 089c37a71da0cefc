"""Reading a VTK file safely: VTK's readers can crash the interpreter on a malformed file."""

from __future__ import annotations

import os
import signal
import time
import warnings
from pathlib import Path

from pierpath.ground.errors import UserError


def probe_vtk(path: Path, ext: str, timeout: float = 120.0) -> None:
    """UserError if VTK's reader crashes the process on `path` (found by fuzzing: a legacy file
    with ``CELLS  10`` aborts, mangled XML segfaults). The file is first read in a forked
    child; a child killed by a signal means a malformed file. Without fork (Windows) or when
    the child hangs, the file is read in-process as before."""
    if not hasattr(os, "fork"):
        return
    import pyvista as pv

    pid = os.fork()
    if pid == 0:  # the child: read, report by exit code only, never return into the caller
        code = 1
        try:
            import faulthandler

            faulthandler.disable()       # its crash is expected: no dump on a dup'ed stderr
            os.dup2(os.open(os.devnull, os.O_WRONLY), 2)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                pv.read(path, force_ext=ext)
            code = 0
        finally:
            os._exit(code)
    deadline = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return
        time.sleep(0.002)
    if os.WIFSIGNALED(status):
        raise UserError(f"{path}: a malformed VTK file (VTK's reader crashed on it with "
                        f"{signal.Signals(os.WTERMSIG(status)).name}); check the counts and "
                        f"sections (POINTS, CELLS, DataArray)")
