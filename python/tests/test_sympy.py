"""Model.from_sympy / from_pfaffian: converted once into the model-file
language, evaluated in Rust; untranslatable functions are refused."""

from __future__ import annotations

import numpy as np
import pytest

import nonholonomic as nh

from conftest import MODELS, optional

sp = optional("sympy", 'sympy is not installed (pip install "./python[sympy]")')


def test_unicycle_from_sympy_equals_the_builtin():
    x, y, th, v, w = sp.symbols("x y theta v omega")
    G = sp.Matrix([[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]])
    m = nh.Model.from_sympy([x, y, th], [v, w], G, angles=[th], name="uni",
                            task={"start": [0, 0, 0], "goal": [0, 1, 0], "horizon": 1.0})
    assert m.state_names == ["x", "y", "theta"] and m.input_names == ["v", "omega"]
    assert m.angles == [False, False, True] and (m.nx, m.nu) == (3, 2)
    ref = nh.Model("unicycle")
    a, b = m.plan(), ref.plan()
    assert a.converged and a.iterations == b.iterations
    assert np.allclose(a.coefficients, b.coefficients, atol=1e-10)
    an, bn = m.analyze(), ref.analyze()
    assert an.growth_vector == bn.growth_vector and an.bracket_generating


def test_car_with_params_and_names():
    # the kinematic car with wheelbase L, given by names and nested lists
    x, y, th, phi, L = sp.symbols("x y theta phi L")
    G = [[sp.cos(th), 0], [sp.sin(th), 0], [sp.tan(phi) / L, 0], [0, 1]]
    m = nh.Model.from_sympy(["x", "y", "theta", "phi"], ["v", "omega"], G, params={L: 1.0},
                            angles=["theta", "phi"])
    assert m.params == {"L": 1.0}
    ref = nh.Model(str(MODELS / "kinematic-car.toml"))
    start, goal = [0, 0, 0, 0], [0.2, 0.5, 0.3, 0]
    a, b = m.plan(start, goal), ref.plan(start, goal)
    assert a.status == b.status
    assert np.allclose(a.coefficients, b.coefficients, atol=1e-9)
    # parameter overrides reach the Rust model
    m2 = m.with_params({"L": 2.0})
    assert m2.params == {"L": 2.0}
    assert not np.allclose(m2.plan(start, goal).coefficients, a.coefficients)


def test_drift_powers_rationals_and_functions():
    x1, x2, u, c = sp.symbols("x1 x2 u c")
    f = [x2**2 / 3 + sp.Rational(1, 2) * sp.exp(-x1), -c * sp.sqrt(1 + x1**2) + sp.cosh(x2) - 1 + sp.pi * 0]
    G = sp.Matrix([[0], [1 + sp.atan(x1) ** 2 + sp.Abs(x2) + 1 / sp.cos(x1) + x1 ** sp.Rational(3, 2) * 0]])
    m = nh.Model.from_sympy([x1, x2], [u], G, f=f, params={c: 0.5})
    r = m.simulate(nh.Control("fourier", 1.0, [[0.1, 0.0, 0.0, 0.0, 0.0]], harmonics=2), start=[0.3, -0.2])
    # compare with a SymPy/numpy RK4 integration of the same equations
    fn = sp.lambdify((x1, x2, u), [f[0] + G[0] * u, (f[1] + G[1] * u).subs(c, 0.5)], "numpy")
    ctl = r.to_dict()["control"]
    T = 1.0

    def uu(t):  # the constant function of the orthonormal Fourier basis
        return ctl["coefficients"][0][0] / np.sqrt(T)

    q, n = np.array([0.3, -0.2]), 2000
    h = T / n
    for i in range(n):
        t = i * h
        k1 = np.array(fn(*q, uu(t)))
        k2 = np.array(fn(*(q + h / 2 * k1), uu(t + h / 2)))
        k3 = np.array(fn(*(q + h / 2 * k2), uu(t + h / 2)))
        k4 = np.array(fn(*(q + h * k3), uu(t + h)))
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(r.final_state, q, atol=1e-8), (r.final_state, q)


@pytest.mark.parametrize(
    "expr,what",
    [
        (lambda x: sp.besselj(0, x), "besselj"),
        (lambda x: sp.Heaviside(x), "Heaviside"),
        (lambda x: sp.floor(x), "floor"),
        (lambda x: sp.atan2(x, 1 + x**2), "atan2"),
        (lambda x: sp.Piecewise((x, x > 0), (0, True)), "Piecewise"),
        (lambda x: sp.Function("h")(x), "h"),
        (lambda x: sp.I * x, "I"),
    ],
)
def test_untranslatable_functions_are_refused(expr, what):
    x, u = sp.symbols("x u")
    with pytest.raises(ValueError, match=f"cannot translate .*{what}"):
        nh.Model.from_sympy([x], [u], [[expr(x)]])


def test_unknown_symbols_and_shapes_are_refused():
    x, y, u, k = sp.symbols("x y u k")
    with pytest.raises(ValueError, match="uses k, which are neither states nor params"):
        nh.Model.from_sympy([x], [u], [[k * x]])
    with pytest.raises(ValueError, match=r"G must be 2×1"):
        nh.Model.from_sympy([x, y], [u], [[x]])
    with pytest.raises(ValueError, match="f must have 2 entries"):
        nh.Model.from_sympy([x, y], [u], [[x], [y]], f=[x])
    with pytest.raises(ValueError, match="angles names z"):
        nh.Model.from_sympy([x], [u], [[1]], angles=["z"])
    # the Rust checks come through as well: a NaN at the point a request uses
    # (the task start here), checked where the model is used, not at load
    m = nh.Model.from_sympy([x], [u], [[sp.sqrt(x - 1)]], task={"start": [0], "goal": [1]})
    with pytest.raises(ValueError, match="evaluates to NaN"):
        m.plan()


def test_from_pfaffian_equals_the_src_file():
    th1, th2, phi = sp.symbols("theta1 theta2 phi")
    m1, m2, l1, d1, d2, M, I, p3 = sp.symbols("m1 m2 l1 d1 d2 M I p3")
    A_, B_, C_, D_, G_, F_, H_ = sp.symbols("A B C D G F H")
    params = {m1: 4.5, m2: 1.5, l1: 0.619, d1: 0.313, d2: 0.287, M: 12.9, I: 0.208, p3: 0.0}
    expressions = {
        A_: M + m1 + m2,
        B_: (M * (m1 * d1**2 + m2 * l1**2) + m1 * m2 * (l1 - d1) ** 2) / A_,
        C_: (M + m1) * m2 * d2**2 / A_,
        D_: m2 * d2 * (M * l1 + m1 * (l1 - d1)) / A_,
        G_: B_ + C_ + 2 * D_ * sp.cos(th2),
        F_: I + G_,
        H_: C_ + D_ * sp.cos(th2),
    }
    t01 = nh.Model.for_task("T01").default_task
    m = nh.Model.from_pfaffian([th1, th2, phi], [[G_, H_, F_]], [p3], controls=[th1, th2], params=params,
                               angles=[th1, th2, phi], expressions=expressions, name="src-pfaffian", task=t01)
    ref = nh.Model(str(MODELS / "src-manipulator-pfaffian.toml"))
    a, b = m.plan(), ref.plan()
    assert a.converged and np.allclose(a.coefficients, b.coefficients, atol=1e-10)
    assert m.input_names == ["s1", "s2"]
    ab = nh.Model("src-manipulator").plan()
    assert np.allclose(a.coefficients, ab.coefficients, atol=1e-9)


def test_sympy_model_pickles():
    import pickle

    x, y, th, v, w = sp.symbols("x y theta v omega")
    m = nh.Model.from_sympy([x, y, th], [v, w], [[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]], angles=[th])
    m2 = pickle.loads(pickle.dumps(m))
    assert m2.text == m.text and m2.state_names == m.state_names
    a = m.plan([0, 0, 0], [0, 1, 0])
    b = m2.plan([0, 0, 0], [0, 1, 0])
    assert np.array_equal(a.coefficients, b.coefficients)
