"""The almost-block-diagonal LU against a dense solve of the same matrix assembled here, and its refusals."""
import numpy as np
import pytest

from robust_planner.methods import abd


def _system(n, n_a, m, seed=0):
    """Random blocks with identity-dominated d1 (as the collocation's) and boundary rows."""
    rng = np.random.default_rng(seed)
    d0 = -np.eye(n) + 0.3 * rng.normal(size=(m - 1, n, n))
    d1 = np.eye(n) + 0.3 * rng.normal(size=(m - 1, n, n))
    bc_a, bc_b = np.zeros((n, n)), np.zeros((n, n))
    bc_a[:n_a] = rng.normal(size=(n_a, n))
    bc_b[n_a:] = rng.normal(size=(n - n_a, n))
    return d0, d1, bc_a, bc_b


def _dense(n_a, d0, d1, bc_a, bc_b):
    """The matrix itself: rows [bc_a; intervals; bc_b], columns node by node."""
    m, n = d0.shape[0] + 1, d0.shape[1]
    dense = np.zeros((n * m, n * m))
    dense[:n_a, :n] = bc_a[:n_a]
    for i in range(m - 1):
        rows = slice(n_a + n * i, n_a + n * (i + 1))
        dense[rows, n * i:n * (i + 1)] = d0[i]
        dense[rows, n * (i + 1):n * (i + 2)] = d1[i]
    dense[n_a + n * (m - 1):, n * (m - 1):] = bc_b[n_a:]
    return dense


@pytest.mark.parametrize("n, n_a, m", [(2, 1, 5), (4, 2, 40), (6, 3, 2), (5, 0, 7), (5, 5, 7), (16, 8, 60),
                                       (7, 2, 11)])
def test_the_blockwise_solve_is_the_dense_one(n, n_a, m):
    blocks = _system(n, n_a, m)
    solve = abd.factor(n_a, *blocks)
    assert callable(solve)
    dense = _dense(n_a, *blocks)
    rhs = np.random.default_rng(1).normal(size=n * m)
    np.testing.assert_allclose(solve(rhs), np.linalg.solve(dense, rhs), rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(dense @ solve(rhs), rhs, rtol=0, atol=1e-9)


def test_row_exchanges_across_the_carried_rows_are_taken():
    """No interval row has an entry in the first column of its node: every pivot there comes from the row
    carried from the block before."""
    n_a = 1
    d0, d1, bc_a, bc_b = _system(2, n_a, 4, seed=2)
    d0[:, :, 0] = 0.0
    rhs = np.arange(1.0, 9.0)
    solve = abd.factor(n_a, d0, d1, bc_a, bc_b)
    np.testing.assert_allclose(solve(rhs), np.linalg.solve(_dense(n_a, d0, d1, bc_a, bc_b), rhs), rtol=1e-10,
                               atol=1e-12)


@pytest.mark.parametrize("spoil", ["zero block column", "nan", "inf in the last block"])
def test_a_singular_or_non_finite_matrix_is_false(spoil):
    n, n_a, m = 4, 2, 6
    d0, d1, bc_a, bc_b = _system(n, n_a, m)
    if spoil == "zero block column":
        d0[:, :, 1] = 0.0
        bc_a[:, 1] = 0.0  # column 1 of node 0 is empty: singular
    elif spoil == "nan":
        d1[3, 0, 0] = np.nan
    else:
        bc_b[n - 1, 0] = np.inf
    assert abd.factor(n_a, d0, d1, bc_a, bc_b) is False


@pytest.mark.parametrize("change, match", [
    (lambda a: (a[0], a[1][:, :3], a[2], a[3], a[4]), "blocks \\(m - 1, n, n\\)"),
    (lambda a: (5, a[1], a[2], a[3], a[4]), "n_a = 5"),
    (lambda a: (a[0], a[1], a[2], a[3][:3], a[4]), "boundary Jacobians"),
])
def test_shapes_other_than_documented_are_refused(change, match):
    d0, d1, bc_a, bc_b = _system(4, 2, 5)
    with pytest.raises(ValueError, match=match):
        abd.factor(*change((2, d0, d1, bc_a, bc_b)))


def test_a_right_hand_side_of_another_length_is_refused():
    d0, d1, bc_a, bc_b = _system(3, 1, 4)
    solve = abd.factor(1, d0, d1, bc_a, bc_b)
    with pytest.raises(ValueError, match="right-hand side of shape \\(12,\\) expected, got \\(11,\\)"):
        solve(np.zeros(11))


def test_kernels_off_leave_the_band_lu(monkeypatch):
    monkeypatch.setenv("ROBUST_PLANNER_KERNELS", "python")
    monkeypatch.setattr(abd, "_lib", [])
    d0, d1, bc_a, bc_b = _system(3, 1, 4)
    assert abd.factor(1, d0, d1, bc_a, bc_b) is None and not abd.available()
