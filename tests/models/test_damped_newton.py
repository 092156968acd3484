"""The shared damped Newton: closed-form roots, chord steps, and each failure status named."""
import numpy as np
import pytest

from models.damped_newton import CONVERGED, NO_DESCENT, NOT_FINITE, SINGULAR, STATUS, damped_newton


def circle_and_line(z, jac):
    """x^2 + y^2 = 4, x = y: root (sqrt 2, sqrt 2) from the first quadrant."""
    x, y = z
    r = np.array([x * x + y * y - 4.0, x - y])
    return r, (np.array([[2 * x, 2 * y], [1.0, -1.0]]) if jac else None)


def test_converges_to_the_closed_form_root():
    z, norm, it, status = damped_newton(circle_and_line, np.array([3.0, 0.5]), tol=1e-12, max_iter=30)
    assert status == CONVERGED and STATUS[status] == "converged"
    assert np.allclose(z, [np.sqrt(2.0), np.sqrt(2.0)], atol=1e-12) and norm <= 1e-12
    assert it <= 15  # chord steps (kept Jacobian) converge linearly, not quadratically


def test_a_function_without_a_root_stops_with_no_descent():
    def no_root(z, jac):  # x^2 + 1 = 0 has no real root; the minimum of the merit is at x = 0
        return np.array([z[0] ** 2 + 1.0]), np.array([[2.0 * z[0]]])

    _, norm, _, status = damped_newton(no_root, np.array([0.3]), tol=1e-9, max_iter=50)
    assert status in (NO_DESCENT, SINGULAR) and norm >= 1.0


def test_creep_mode_keeps_iterating_where_stop_mode_gives_up():
    def no_root(z, jac):
        return np.array([z[0] ** 2 + 1.0]), np.array([[2.0 * z[0]]])

    *_, it_stop, _ = damped_newton(no_root, np.array([0.3]), tol=1e-9, max_iter=20, on_no_descent="stop")
    *_, it_creep, _ = damped_newton(no_root, np.array([0.3]), tol=1e-9, max_iter=20, on_no_descent="creep")
    assert it_creep > it_stop


def test_a_singular_jacobian_and_a_non_finite_residual_are_named():
    flat = lambda z, jac: (np.array([1.0, 1.0]), np.zeros((2, 2)))  # noqa: E731
    assert damped_newton(flat, np.zeros(2), tol=1e-9, max_iter=5)[3] == SINGULAR
    nan = lambda z, jac: (np.array([np.nan]), np.eye(1))  # noqa: E731
    assert damped_newton(nan, np.zeros(1), tol=1e-9, max_iter=5)[3] == NOT_FINITE


def test_an_unknown_stall_policy_is_refused():
    with pytest.raises(ValueError, match="on_no_descent"):
        damped_newton(circle_and_line, np.ones(2), tol=1e-9, max_iter=5, on_no_descent="retry")
