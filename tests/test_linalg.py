"""The bordered banded LU against SuperLU on the swimmer's own Jacobians."""

import dataclasses

import numpy as np
import pytest
from scipy.sparse.linalg import splu

import rodsim
from rodsim.linalg import BorderedBanded
from rodsim.params import Numerics
from rodsim.swimmer import SwimmerDAE


@pytest.mark.parametrize("mode", ["magnetic", "motor", "rotation"])
@pytest.mark.parametrize("N", [9, 41, 161])
@pytest.mark.parametrize("cj", [0.0, 1e4])
def test_bordered_banded_solve_equals_sparse_lu(mode, N, cj):
    sw = rodsim.preset("salmonella" if mode == "motor" else "abf")
    if mode == "rotation":
        sw = dataclasses.replace(sw, mode="rotation", rotation_rate=100.0)
    d = SwimmerDAE(sw, Numerics(nodes=N))
    rng = np.random.default_rng(N)
    y = 0.1 * rng.standard_normal(d.n)
    yp = rng.standard_normal(d.n)
    Jy, Jyp = d.jacobian_data(y, yp)
    data = Jy + cj * Jyp
    bb = BorderedBanded(d.sparsity)
    # the band: a bending stencil couples nodes two apart, 4 unknowns per node
    assert bb.kl <= 11 and bb.ku <= 11
    assert bb.factor(data)
    M = d.matrix(data).tocsc()
    r = rng.standard_normal(d.n)
    x = bb.solve(r)
    x_ref = splu(M).solve(r)
    # two backward-stable solves of one system: they differ by cond(M) eps
    cond = np.linalg.cond(M.toarray())
    assert np.max(np.abs(x - x_ref)) <= 100 * cond * np.finfo(float).eps * np.max(np.abs(x_ref))


def test_singular_matrix_is_reported():
    d = SwimmerDAE(rodsim.preset("abf"), Numerics(nodes=21))
    y = np.zeros(d.n)
    Jy, _ = d.jacobian_data(y, y)
    data = Jy.copy()
    # zero the columns of one free node: singular band
    M = d.matrix(data).tocsc()
    for col in (0, 1, 2, 3):
        data[M.indptr[col]:M.indptr[col + 1]] = 0.0
    assert not BorderedBanded(d.sparsity).factor(data)
