"""Shared test helpers: the command line in a real process, and small (fast) cases.

* :func:`rodsim_process` runs ``python -m rodsim ...`` in a subprocess with single-threaded
  BLAS/OpenMP and the source tree first on ``PYTHONPATH`` (so a test sees the code it
  tests, installed or not);
* :func:`small` gives the presets at the fewest intervals per turn accepted (4), the
  resolution of the tests that check behaviour rather than accuracy;
* the approx guard (:func:`approx`, installed as ``pytest.approx`` for the whole suite): a
  comparison whose tolerance would be set by pytest's unstated absolute floor fails.
"""

from __future__ import annotations

import math
import numbers
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rodsim.params import MIN_INTERVALS_PER_TURN, Numerics, preset

ROOT = Path(__file__).resolve().parents[1]


# --- the approx guard (issue 25) ----------------------------------------------------------------------------------
# pytest.approx(x, rel=r) keeps a default absolute tolerance of 1e-12, larger than most of rodsim's SI quantities
# (B ~ 5e-15 N s, D ~ 2e-19 N m s, EI ~ 5e-20 N m^2): such a comparison passes whatever the value. The guard below
# makes every approx whose tolerance that floor would set fail, unless the test states its absolute tolerance
# (``abs=``: 0 for a purely relative check, or a scale times a measured round-off), or compares a non-dimensional
# quantity of order one.
_PYTEST_APPROX = pytest.approx
DEFAULT_REL, DEFAULT_ABS = 1e-6, 1e-12  # pytest's defaults


class ApproxFloorError(AssertionError):
    """An approx comparison whose tolerance is pytest's unstated absolute floor."""


def _magnitudes(expected):
    """Absolute values of the numbers in ``expected`` (scalar, array, sequence or mapping; others skipped)."""
    if isinstance(expected, dict):
        expected = list(expected.values())
    if isinstance(expected, (bool, str, bytes)) or expected is None:
        return []
    if isinstance(expected, numbers.Number):
        return [abs(complex(expected))]
    if isinstance(expected, (list, tuple)):
        return [m for e in expected for m in _magnitudes(e)]
    try:
        a = np.asarray(expected)
    except Exception:  # noqa: BLE001 - whatever approx itself will reject
        return []
    if a.dtype.kind in "biufc":
        return list(np.abs(a.astype(complex)).ravel())
    return [m for e in a.ravel() for m in _magnitudes(e)] if a.dtype == object else []


def approx(expected, rel=None, abs=None, nan_ok: bool = False):
    """``pytest.approx`` that refuses an unstated absolute floor.

    Without ``abs=``, pytest's tolerance of an expected value ``e`` is ``max(rel |e|, 1e-12)``; when
    ``1e-12 > rel |e|`` for any element (``rel`` 1e-6 when not given) the floor, not ``rel``, decides,
    and for ``|e| <= 1e-12`` the check cannot fail. That raises :class:`ApproxFloorError`. Passing
    ``abs=`` (with the reason beside it) states the absolute tolerance and is accepted as written.
    """
    if abs is None:
        r = DEFAULT_REL if rel is None else rel
        bad = [m for m in _magnitudes(expected) if math.isfinite(m) and DEFAULT_ABS > r * m]
        if bad:
            m = min(bad)
            raise ApproxFloorError(
                f"pytest.approx tolerance set by the unstated absolute floor {DEFAULT_ABS:g}: expected magnitude "
                f"{m:.3g}, rel {r:g} gives {r * m:.3g}; compare a non-dimensional quantity or pass abs= "
                f"(0 for a purely relative check) with its reason (tests/conftest.py, issue 25)")
    return _PYTEST_APPROX(expected, rel=rel, abs=abs, nan_ok=nan_ok)


pytest.approx = approx


def load_script(relpath: str, name: str):
    """The script ``ROOT / "scripts" / relpath`` imported as module ``name`` (registered in ``sys.modules``, where a
    dataclass of it looks its module up): the scripts are not a package."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / relpath)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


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
