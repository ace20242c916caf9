"""The core's checks on the extra rows a composer (``obstacle-mpc``) sends with a step: shape,
finite values and the declared non-zero pattern, for the ΔU block and the slack block alike.
"""

import numpy as np
import pytest

from mjquad.control.linear_model import LinearModel
from mjquad.control.mpc_core import ExtraSpec, ExtraStep, LinearMPC

HU = 5  # control horizon [steps]


def _mpc() -> LinearMPC:
    """A double integrator (T = 0.1 s) with two extra rows on Δu(k), Δu(k+1) and two slacks,
    row j on slack j only (the obstacle MPC's layout: one slack per obstacle's rows).
    """
    T = 0.1
    model = LinearModel(np.array([[1.0, T], [0.0, 1.0]]), np.array([[0.5 * T * T], [T]]), np.array([[1.0, 0.0]]), dt_s=T)
    pattern_du = np.zeros((2, HU), dtype=bool)
    pattern_du[:, :2] = True
    spec = ExtraSpec(2, np.full(2, 10.0), np.zeros(2), np.full(2, np.inf), pattern_du, np.eye(2, dtype=bool))
    return LinearMPC(model, 20, HU, 1, Q=1.0, R=0.05, u_min=-1.0, u_max=1.0, extra=spec)


def _solve(mpc: LinearMPC, **rows):
    return mpc.solve(np.zeros(2), np.zeros(1), np.full((20, 1), 0.5), ExtraStep(lower=np.full(2, -1.0), **rows))


def _rows_du(value: float = 1.0) -> np.ndarray:
    r = np.zeros((2, HU))
    r[:, :2] = value
    return r


def test_rows_on_their_pattern_are_taken_with_signed_zeros_off_it():
    mpc = _mpc()
    r_du = _rows_du()
    r_du[0, 3] = -0.0  # a zero is a zero, whatever its sign
    _solve(mpc, rows_du=r_du, rows_s=np.eye(2))
    np.testing.assert_array_equal(mpc.A_con[-2:], np.hstack([r_du, np.eye(2)]))  # the extra rows come last


@pytest.mark.parametrize("block", ["rows_du", "rows_s"])
def test_a_non_zero_off_the_pattern_is_rejected_in_either_block(block):
    rows = {"rows_du": _rows_du(), "rows_s": np.eye(2)}
    rows[block][0, -1] = 1e-300  # off the pattern in both blocks (row 0 has no slack 1 and no Δu(k+4))
    with pytest.raises(ValueError, match="pattern"):
        _solve(_mpc(), **rows)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("block", ["rows_du", "rows_s"])
def test_a_non_finite_value_is_rejected_before_the_pattern_is_looked_at(block, bad):
    rows = {"rows_du": _rows_du(), "rows_s": np.eye(2)}
    rows[block][1, -1] = bad  # off the pattern too: the non-finite value is what is reported
    with pytest.raises(ValueError, match="non-finite"):
        _solve(_mpc(), **rows)


def test_rows_of_the_wrong_shape_are_rejected():
    with pytest.raises(ValueError, match="rows_s"):
        _solve(_mpc(), rows_du=_rows_du(), rows_s=np.eye(3))
    with pytest.raises(ValueError, match="rows_du"):
        _solve(_mpc(), rows_du=np.zeros((2, HU + 1)))
