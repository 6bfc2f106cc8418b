"""The compiled kernels (rodsim.kernels, numba) against the NumPy reference, and the RODSIM_KERNELS switch.

Every comparison is with the reference path of the same formulas (rod.analytic's complex-step
Hessian, rod.jet's drag jets), never with a value taken from the compiled code itself.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import rodsim
from rodsim import Numerics, kernels, preset
from rodsim.rod import energy as E
from rodsim.swimmer import SwimmerDAE

needs_numba = pytest.mark.skipif(not kernels.available(), reason="numba not installed (the 'fast' extra)")

#: round-off bound of a kernel value against the reference, relative to the largest entry. Measured over
#: CASES, random shapes of 1% and 3% of the edge length, two seeds: at most 2.3e-15 for the Hessian (the
#: reference's own jets differ from it by up to 3.6e-15), 3.4e-16 for gradients, residuals and Jacobians;
#: 1e-13 leaves 40x without admitting a wrong term (a wrong sign or a missing term is O(1)). At 10% some
#: stencils come near folding (|H| up to 1e5 x its usual size) and the compiled Hessian is 5.8e-13 off
#: (the reference paths agree to 1.2e-14 there): round-off amplified by that conditioning
ROUNDOFF = 1e-13
SHAPE = 0.03


def _state(sw, N, seed, size):
    d = SwimmerDAE(sw, Numerics(nodes=N))
    rng = np.random.default_rng(seed)
    y = d.initial_state()
    ns = d.n - d.n_border
    y[:ns] += size * rng.standard_normal(ns)
    yp = 0.1 * size * rng.standard_normal(d.n)
    return d, y, yp


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(a))))


CASES = [("abf", {}, 40), ("salmonella", {}, 40), ("abf", {"motion": "free"}, 40),
         ("abf", {"mode": "motor"}, 194), ("abf", {"mode": "rotation", "translation": "held"}, 40)]


@needs_numba
@pytest.mark.parametrize("name,over,N", CASES)
def test_compiled_rod_and_drag_equal_the_reference_to_roundoff(name, over, N):
    sw = dataclasses.replace(preset(name), **over)
    d, y, yp = _state(sw, N, 1, SHAPE)
    st = d.unpack(y, yp)
    out = {}
    for kb in ("numpy", "compiled"):
        with kernels.use(kb):
            g = E.gradient(d.ref, st.dX, st.th)
            hg, hr, hc, hv = E.hessian_triplets(d.ref, st.dX, st.th)
            loads = d.hydro.loads(st.X, st.Xd, st.thd, st.V, st.Omega)
            (F, Tq), (T, Tt) = d.hydro.jets(st.X, st.Xd, st.thd, st.V, st.Omega)
            jets = [j.v for j in F + Tq + Tt] + [T.v] + [j.g for j in F + Tq + Tt] + [T.g]
            # the couples about the edge tangents: their nodal forces and jets (issue 24, rod.energy)
            Tc = d.hydro.loads(st.X, st.Xd, st.thd, st.V, st.Omega)[1]
            couple = [E.couple_forces(d.ref, st.dX, Tc)] + [q.v for q in E.couple_force_jets(d.ref, st.dX, T)] \
                + [q.g for q in E.couple_force_jets(d.ref, st.dX, T)]
            out[kb] = dict(g=g, hg=hg, hv=hv, hrc=(hr, hc), loads=loads, jets=jets, couple=couple, res=d.residual(y, yp),
                           jac=d.jacobian_data(y, yp))
    a, b = out["numpy"], out["compiled"]
    assert _rel(a["g"], b["g"]) < ROUNDOFF
    # the gradient beside the Hessian: the reference takes the real part of its complex step (whose complex
    # sqrt, division, ... round differently from the real ones: 3.3e-13 off its own real gradient, salmonella),
    # the kernel's dual-number functions give the real gradient's own arithmetic
    assert _rel(a["g"], b["hg"]) < ROUNDOFF
    assert _rel(a["hv"], b["hv"]) < ROUNDOFF
    assert all(np.array_equal(p, q) for p, q in zip(a["hrc"], b["hrc"]))
    for p, q in zip(a["loads"], b["loads"]):
        assert _rel(p, q) < ROUNDOFF
    for p, q in zip(a["jets"], b["jets"]):
        if np.max(np.abs(p)) > 0:
            assert _rel(p, q) < ROUNDOFF
        else:
            assert np.max(np.abs(q)) == 0.0
    # measured: forces and values bit for bit, their derivatives (complex step against forward-mode jets) <= 4e-16
    for p, q in zip(a["couple"], b["couple"]):
        assert _rel(p, q) < ROUNDOFF
    assert _rel(a["res"], b["res"]) < ROUNDOFF
    for p, q in zip(a["jac"], b["jac"]):
        assert _rel(p, q) < ROUNDOFF


@needs_numba
def test_compiled_hessian_is_the_derivative_of_the_compiled_gradient():
    # independent of the reference: central differences of the compiled gradient along a unit direction.
    # Measured (abf, N = 30, 3% shape): errors 6.44e-5, 1.61e-5, 4.02e-6 at h = 1e-3, 5e-4, 2.5e-4 (ratio
    # 4.00: the O(h^2) truncation of a consistent Hessian) and 6.5e-11 at h = 1e-6 (near the round-off
    # floor, 1.7e-11 at 1e-7); a wrong Hessian entry would stall the ratio near 1
    sw = preset("abf")
    d, y, yp = _state(sw, 30, 2, SHAPE)
    st = d.unpack(y, yp)
    N = d.N
    with kernels.use("compiled"):
        g, rows, cols, vals = E.hessian_triplets(d.ref, st.dX, st.th)
        H = np.zeros((4 * N - 1, 4 * N - 1))
        np.add.at(H, (rows, cols), vals)
        v = np.random.default_rng(5).standard_normal(4 * N - 1)
        v /= np.linalg.norm(v)

        def err(h):
            x0 = np.concatenate([st.dX.ravel(), st.th])
            gp, gm = (E.gradient(d.ref, x[: 3 * N].reshape(N, 3), x[3 * N :]) for x in (x0 + h * v, x0 - h * v))
            return _rel(H @ v, (gp - gm) / (2 * h))

    e1, e2 = err(1e-3), err(5e-4)
    assert 3.9 < e1 / e2 < 4.1
    assert err(1e-6) < 1e-9


@needs_numba
def test_a_run_is_the_same_with_either_kernels():
    sw = preset("abf")
    num = Numerics(nodes=40)
    res = {}
    for kb in ("numpy", "compiled"):
        with kernels.use(kb):
            res[kb] = rodsim.run(sw, num, theory=False)
    a, b = res["numpy"], res["compiled"]
    assert a.status == b.status == "steady"
    # the solvers see the residual and Jacobian to round-off; their paths (steps, Newton iterations) are
    # the same, and the results agree to round-off amplified by the extrapolation and by delta U's
    # cancellation (measured on the default run: U 5e-16, delta z(L) 5e-13, delta U 1.2e-11)
    assert a.steps == b.steps
    for k in ("U", "omega"):
        assert getattr(b, k) == pytest.approx(getattr(a, k), rel=1e-12, abs=0)
    assert b.delta_z_L == pytest.approx(a.delta_z_L, rel=1e-9, abs=0)
    assert b.delta_U == pytest.approx(a.delta_U, rel=1e-8, abs=0)


@needs_numba
def test_pairwise_sum_is_numpys_sum_bit_for_bit():
    # the drag totals inside the compiled residual: NumPy's pairwise summation (blocks of 128 with 8
    # accumulators, halves above), whatever the length; spread magnitudes make any other order show
    from rodsim.kernels.residual import pairwise_sum

    rng = np.random.default_rng(3)
    for n in list(range(0, 300)) + [511, 512, 513, 1000, 1539, 3074, 8193, 20001]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)
        assert pairwise_sum(a) == np.sum(a), n


@needs_numba
@pytest.mark.parametrize("name,over,N", CASES)
def test_single_call_residual_and_jacobian_equal_the_layered_ones_bit_for_bit(name, over, N):
    # kernels.residual / kernels.assemble: the same kernels in the same order as the layered path
    # (unpack, the drag model, the rod's forces; _values' parts scattered one by one), so the same digits
    from rodsim.kernels.scatter import scatter_parts

    sw = dataclasses.replace(preset(name), **over)
    d, y, yp = _state(sw, N, 4, SHAPE)
    with kernels.use("compiled"):
        own = d._own_rft
        assert own is d.hydro
        r1, (Jy1, Jyp1) = d.residual(y, yp), d.jacobian_data(y, yp)
        J = scatter_parts(d._slot_all, 2 * d.nnz + 1, d._values(y, yp, parts=True))
        d._own_rft = None  # the layered path
        try:
            r2 = d.residual(y, yp)
        finally:
            d._own_rft = own
        again = d.jacobian_data(y, yp)  # the same state again: the kept sums, read-only
    assert np.array_equal(r1, r2)
    assert np.array_equal(Jy1, J[: d.nnz]) and np.array_equal(Jyp1, J[d.nnz : 2 * d.nnz])
    # and _values' parts are those its NumPy form concatenates
    assert np.array_equal(J, np.bincount(d._slot_all, weights=d._values(y, yp), minlength=2 * d.nnz + 1))
    assert np.array_equal(again[0], Jy1) and not again[0].flags.writeable


@needs_numba
@pytest.mark.parametrize("name,over,N", CASES[:3])
def test_compiled_checks_of_the_ida_loop_equal_numpys_bit_for_bit(name, over, N):
    # the pencil product J v (SciPy's CSR products), the edge turn and the shape rate (the stopping test)
    from rodsim.kernels.sparse import pencil_matvec
    from rodsim.steady import ida

    sw = dataclasses.replace(preset(name), **over)
    rng = np.random.default_rng(6)
    for size in (1e-4, SHAPE, 0.3):
        d, y, yp = _state(sw, N, int(rng.integers(100)), size)
        Jy, Jyp = d.jacobian_data(y, yp)
        A, B = d.matrix(Jy).tocsr(), d.matrix(Jyp).tocsr()
        indptr, indices, perm = ida.csr_order(d.sparsity)
        assert np.array_equal(indptr, A.indptr) and np.array_equal(indices, A.indices)
        assert np.array_equal(Jy[perm], A.data) and np.array_equal(Jyp[perm], B.data)
        v, cj = rng.standard_normal(d.n), float(10.0 ** rng.uniform(-3, 6))
        out = np.empty(d.n)
        pencil_matvec(indptr, indices, Jy[perm], Jyp[perm], v, cj, out)
        assert np.array_equal(out, A @ v + cj * (B @ v))
        got = {}
        for kb in ("numpy", "compiled"):
            with kernels.use(kb):
                got[kb] = (ida.max_edge_turn(d, y), ida.shape_rate(d, y, yp, 2.5))
        assert got["numpy"] == got["compiled"]


def test_the_switch_names_the_variable_and_what_is_allowed():
    env = dict(os.environ, RODSIM_KERNELS="fortran")
    p = subprocess.run([sys.executable, "-c", "from rodsim import kernels; kernels.backend()"], env=env,
                       capture_output=True, text=True)
    assert p.returncode != 0
    assert "RODSIM_KERNELS = 'fortran': must be one of auto, numpy, compiled" in p.stderr
    with pytest.raises(kernels.KernelError, match="must be one of"):
        with kernels.use("cuda"):
            pass
    with kernels.use("numpy"):
        assert kernels.backend() == "numpy"


def test_numpy_kernels_do_not_import_numba():
    env = dict(os.environ, RODSIM_KERNELS="numpy")
    code = ("import sys, rodsim; from rodsim import preset, Numerics; rodsim.run(preset('abf'), Numerics(nodes=40, "
            "extrapolate=False), theory=False); print('numba' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert p.stdout.strip() == "False"


@needs_numba
@pytest.mark.slow
def test_kernels_compile_without_a_cache_location():
    # no writable cache location (numba raises at decoration): the kernels are compiled in the process
    # and give the same residual; costs one compilation (~10-20 s), hence slow
    code = """
import numba.core.caching as C
C.CacheImpl._locator_classes = []
from rodsim import kernels, preset, Numerics
from rodsim.kernels import _jit
from rodsim.swimmer import SwimmerDAE
import numpy as np
d = SwimmerDAE(preset("abf"), Numerics(nodes=30))
y = d.initial_state(); yp = np.zeros(d.n)
with kernels.use("numpy"):
    a = d.residual(y, yp)
with kernels.use("compiled"):
    b = d.residual(y, yp)
print(_jit.CACHED["ok"], float(np.max(np.abs(a - b)) / np.max(np.abs(a))))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    ok, diff = p.stdout.split()
    assert ok == "False" and float(diff) < ROUNDOFF


@needs_numba
def test_prepare_compiles_every_kernel_a_run_calls_before_its_clock_starts():
    # a fresh process: after prepare() no kernel gains a signature during runs (nothing compiles against
    # wall_time_max), whatever the resolution or motion; prepare() runs once per process
    code = """
import dataclasses, json, numba
from rodsim import kernels, preset, Numerics
from rodsim.solve import run
from rodsim.kernels import warmup, rod, drag, scatter, couple, sparse, guards, residual, assemble
def sigs():
    return {f"{m.__name__}.{k}": len(v.signatures) for m in (rod, drag, scatter, couple, sparse, guards, residual,
                                                             assemble)
            for k, v in vars(m).items()
            if isinstance(v, numba.core.registry.CPUDispatcher)}
first = warmup.prepare()
before = sigs()
run(preset("abf"), Numerics(nodes=40, extrapolate=False), theory=False)
run(dataclasses.replace(preset("salmonella"), motion="free"), Numerics(nodes=30, extrapolate=False), theory=False)
print(json.dumps([first, warmup.prepare(), before, sigs()]))
"""
    env = dict(os.environ, RODSIM_KERNELS="compiled")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    first, second, before, after = json.loads(p.stdout)
    assert first > 0.0 and second == 0.0
    assert before == after
    entries = {"rod.gradient", "rod.hessian", "drag.loads", "drag.node_jets", "drag.edge_jets", "scatter.scatter_times",
               "scatter.scatter_scaled", "couple.forces", "couple.force_jets", "sparse.pencil_matvec",
               "guards.min_edge_cosine", "guards.largest_norms", "residual.rft_rows",
               "assemble.rft_jacobian"}
    assert {k.removeprefix("rodsim.kernels.") for k, n in before.items() if n > 0} >= entries  # what the solvers call


def test_the_cli_refuses_a_bad_switch_in_one_line_before_any_output(tmp_path):
    """A bad RODSIM_KERNELS is bad input: one line, exit 2, no campaign folder created (no case recorded as failed)."""
    env = dict(os.environ, RODSIM_KERNELS="fortran")
    out = tmp_path / "camp"
    p = subprocess.run([sys.executable, "-m", "rodsim", "campaign", "--out", str(out)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == ["rodsim: error: RODSIM_KERNELS = 'fortran': must be one of auto, numpy, compiled"]
    assert not out.exists()


def test_the_dual_module_is_its_generators_output():
    # rodsim/kernels/dual.py is written by scripts/gen_dual.py (numba cannot build tuples in loops): an edit of
    # either alone would leave the Hessian's tangents out of step with the complex step they replace
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    res = subprocess.run([sys.executable, str(root / "scripts" / "gen_dual.py"), "--check"], capture_output=True)
    assert res.returncode == 0, "rodsim/kernels/dual.py differs from `python scripts/gen_dual.py`'s output"


def test_the_kernels_compile_with_the_slp_vectoriser_and_leave_numba_s_setting_alone(monkeypatch):
    # rodsim.kernels._jit turns LLVM's SLP vectoriser on only while numba compiles a kernel (numba's own default is
    # off): numba's compile of a fresh kernel must see it on, and numba.config be as it was afterwards
    numba = pytest.importorskip("numba")
    from numba.core.dispatcher import Dispatcher

    from rodsim.kernels import _jit

    seen = []
    original = Dispatcher.compile

    def spy(self, sig):
        seen.append(numba.config.SLP_VECTORIZE)
        return original(self, sig)

    monkeypatch.setattr(Dispatcher, "compile", spy)
    before = numba.config.SLP_VECTORIZE

    @_jit.jit
    def twice(x):
        return 2.0 * x

    assert twice(1.5) == 3.0
    assert seen and all(v == _jit.CODEGEN["SLP_VECTORIZE"] for v in seen)
    assert numba.config.SLP_VECTORIZE == before
