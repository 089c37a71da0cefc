"""OpenFOAM on this machine: where it is installed, its environment, and running a utility."""

from __future__ import annotations

import logging
import os
import re
import shutil
import subprocess
from pathlib import Path

from cfd.openfoam.results import diverged, fatal_message
from pierpath.ground.errors import UserError

log = logging.getLogger(__name__)

#: Debian's share folder of the openfoam package (its etc/ holds the mandatory controlDict).
DEFAULT_SHARE = Path("/usr/share/openfoam")


def _share_dir() -> Path:
    """The OpenFOAM project folder: $WM_PROJECT_DIR, Debian's default, or the `dpkg -L` one."""
    env = os.environ.get("WM_PROJECT_DIR")
    if env and (Path(env) / "etc" / "controlDict").is_file():
        return Path(env)
    if (DEFAULT_SHARE / "etc" / "controlDict").is_file():
        return DEFAULT_SHARE
    if shutil.which("dpkg"):
        out = subprocess.run(["dpkg", "-L", "openfoam"], capture_output=True, text=True,
                             check=False).stdout
        for line in out.splitlines():
            if line.endswith("/etc/controlDict"):
                return Path(line).parent.parent
    return DEFAULT_SHARE


def foam_env() -> dict:
    """The environment OpenFOAM's utilities need (FOAM_ETC, WM_PROJECT_DIR, MPI as root)."""
    share = _share_dir()
    env = dict(os.environ)
    env.update({
        "WM_PROJECT_DIR": str(share),
        "FOAM_ETC": str(share / "etc"),
        "WM_PROJECT": "OpenFOAM",
        "FOAM_SIGFPE": "true",
        "OMPI_ALLOW_RUN_AS_ROOT": "1",
        "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
        "OMPI_MCA_rmaps_base_oversubscribe": "1",
    })
    return env


def openfoam_available() -> bool:
    """True when simpleFoam, gmshToFoam and the share folder are there."""
    return (shutil.which("simpleFoam") is not None and shutil.which("gmshToFoam") is not None
            and (_share_dir() / "etc" / "controlDict").is_file())


def openfoam_version() -> str:
    """The installed OpenFOAM version (Debian package version, e.g. '1912.200626-1+b1')."""
    if shutil.which("dpkg-query"):
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "openfoam"],
                             capture_output=True, text=True, check=False)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    return "unknown"


#: Seconds between two progress lines in a log file (a terminal's line is updated each second).
PROGRESS_PERIOD = 30.0
_TIME_LINE = re.compile(r"^Time = (\S+)\s*$", re.MULTILINE)
_RESIDUAL_LINE = re.compile(r"Solving for (\w+), Initial residual = ([^,]+),")


def progress_line(text: str) -> str | None:
    """'iteration N: Ux 1.2e-03, p 4.5e-02, …' from the last complete iteration in `text`."""
    times = list(_TIME_LINE.finditer(text))
    if not times:
        return None
    last = times[-2] if len(times) > 1 else times[-1]
    block = text[last.end(): times[-1].start()] if len(times) > 1 else text[last.end():]
    residuals: dict[str, str] = {}
    for m in _RESIDUAL_LINE.finditer(block):
        residuals.setdefault(m.group(1), f"{float(m.group(2)):.2e}")
    shown = ", ".join(f"{k} {v}" for k, v in residuals.items())
    return f"iteration {last.group(1)}" + (f": {shown}" if shown else "")


def follow_log(proc: subprocess.Popen, logfile: Path, name: str,
               timeout: float | None = None) -> None:
    """Wait for `proc`, showing its progress from `logfile`: on a terminal one line updated in
    place (iteration and initial residuals), otherwise a log line every PROGRESS_PERIOD
    seconds (the workflow's log). Kills `proc` and raises TimeoutExpired after `timeout`."""
    import sys
    import time

    tty = sys.stderr.isatty()
    start = last_log = time.monotonic()
    shown = None
    while True:
        try:
            proc.wait(timeout=1.0)
            break
        except subprocess.TimeoutExpired:
            pass
        now = time.monotonic()
        if timeout is not None and now - start > timeout:
            proc.kill()
            proc.wait()
            raise subprocess.TimeoutExpired(proc.args, timeout)
        try:
            line = progress_line(logfile.read_text(errors="replace")[-20000:])
        except OSError:
            line = None
        if line and line != shown:
            if tty:
                sys.stderr.write(f"\r{name}: {line}"[:160].ljust(80))
                sys.stderr.flush()
            elif now - last_log >= PROGRESS_PERIOD:
                log.info("%s: %s", name, line)
                last_log = now
            shown = line
    if tty and shown:
        sys.stderr.write("\n")


def run_utility(cmd: list[str], case_dir: Path, name: str, timeout: float | None = None) -> Path:
    """Run one OpenFOAM utility in `case_dir`, its output in log.<name>; UserError on failure."""
    logfile = case_dir / f"log.{name}"
    log.info("running %s in %s", " ".join(cmd), case_dir)
    try:
        with open(logfile, "w") as fh:
            proc = subprocess.Popen(cmd, cwd=case_dir, env={**foam_env(), "PWD": str(case_dir)},
                                    stdout=fh, stderr=subprocess.STDOUT)
            follow_log(proc, logfile, name, timeout)
    except FileNotFoundError:
        raise UserError(f"{cmd[0]} not found: install Debian's openfoam package") from None
    except subprocess.TimeoutExpired:
        raise UserError(f"{name} did not finish within {timeout:g} s (see {logfile})") from None
    if proc.returncode != 0:
        text = logfile.read_text(errors="replace")
        if name.startswith("simpleFoam") and diverged(text):
            raise UserError(f"simpleFoam diverged (floating point exception / NaN residuals) in "
                            f"{case_dir}: see {logfile}")
        last = fatal_message(text)
        raise UserError(f"OpenFOAM utility {name} failed (exit {proc.returncode}): see "
                        f"{logfile}{': ' + last[:200] if last else ''}")
    return logfile


