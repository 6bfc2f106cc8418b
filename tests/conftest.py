"""Shared test helpers: the command line in a real process, and small (fast) cases.

* :func:`rodsim_process` runs ``python -m rodsim ...`` in a subprocess with single-threaded
  BLAS/OpenMP and the source tree first on ``PYTHONPATH`` (so a test sees the code it
  tests, installed or not);
* :func:`small` gives the presets at the fewest intervals per turn accepted (4), the
  resolution of the tests that check behaviour rather than accuracy.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rodsim.params import MIN_INTERVALS_PER_TURN, Numerics, preset

ROOT = Path(__file__).resolve().parents[1]


def rodsim_process(args, cwd=None, timeout: float = 120, text: bool = False, module: str = "rodsim.cli",
                   env: dict | None = None) -> subprocess.CompletedProcess:
    """``python -m <module> *args`` in a real process; returns the completed process (stdout, stderr captured)."""
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=cwd, capture_output=True,
                          timeout=timeout, env=process_env(**(env or {})), text=text)


def process_env(**extra) -> dict:
    """The environment of a test's subprocess: single-threaded BLAS/OpenMP, the source tree first on
    ``PYTHONPATH``, plus ``extra``."""
    e = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", **extra)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    return e


def small_nodes(swimmer) -> int:
    """The fewest nodes accepted for ``swimmer``: 4 intervals per turn (abf: 34, salmonella: 26)."""
    return Numerics(intervals_per_turn=MIN_INTERVALS_PER_TURN).nodes_for(swimmer)


def small(name: str = "abf", **kw):
    """``(swimmer, Numerics)`` of a preset at the coarsest accepted resolution (single level unless asked)."""
    sw = preset(name, **{k: v for k, v in kw.items() if k not in ("extrapolate", "levels")})
    nu = Numerics(nodes=small_nodes(sw), extrapolate=kw.get("extrapolate", False), levels=kw.get("levels", 3))
    return sw, nu


@pytest.fixture
def cli_process():
    """The :func:`rodsim_process` helper as a fixture."""
    return rodsim_process


# --- campaign tests ---------------------------------------------------------------------------------------------
#: columns that differ between two runs of the same case (timings)
VOLATILE = {"wall_time_s"}


def tiny_campaign(analyses: str) -> str:
    """A 4-case campaign (abf at 30 and 45 deg, P = 0.01 and 0.035, 34 nodes) with the given ``analyses``
    (a TOML list)."""
    return f"""
name = "tiny"
analyses = {analyses}
[numerics]
nodes = 34
[[group]]
name = "abf"
preset = "abf"
[group.sweep]
alpha_deg = [30.0, 45.0]
P = [0.01, 0.035]
"""


def write_file(d, text: str, name: str = "tiny.toml"):
    """``text`` written to ``d / name``; returns the path."""
    p = Path(d) / name
    p.write_text(text)
    return p


def campaign_args(name, out, workers=0, **kw):
    """The parsed arguments of ``rodsim campaign name --out out`` (quiet, in-process by default)."""
    import argparse

    ns = argparse.Namespace(name=str(name), out=str(out), workers=workers, scheduler=None, export_shapes=False,
                            quiet=True, report_only=False)
    for k, v in kw.items():
        setattr(ns, k, v)
    return ns


def read_table(path, volatile=VOLATILE):
    """``cases.csv`` as a list of dicts, without the ``volatile`` columns."""
    import csv

    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in volatile} for r in csv.DictReader(f)]
