"""OpenFOAM on this machine: where it is installed, its environment, and running a utility."""

from __future__ import annotations

import logging
import os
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


def run_utility(cmd: list[str], case_dir: Path, name: str, timeout: float | None = None) -> Path:
    """Run one OpenFOAM utility in `case_dir`, its output in log.<name>; UserError on failure."""
    logfile = case_dir / f"log.{name}"
    log.info("running %s in %s", " ".join(cmd), case_dir)
    try:
        with open(logfile, "w") as fh:
            proc = subprocess.run(cmd, cwd=case_dir, env={**foam_env(), "PWD": str(case_dir)},
                                  stdout=fh, stderr=subprocess.STDOUT, timeout=timeout,
                                  check=False)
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


