"""The generated dynamics as a right-hand side for ``scipy.integrate.solve_ivp``.

``ode(u=..., p=..., d=...)`` returns ``f(t, x)`` = dx/dt of Eqs 52, 53, 58 (the compiled
``<model>_dynamics``) in solve_ivp's convention: ``x`` of shape (n,) gives (n,), and with
``vectorized=True`` solve_ivp's ``x`` of shape (n, k) is evaluated in one batched C call
and gives (n, k), n the model's states (the paper's six; paper_inductance's eight, the
currents last, at an L_i > 0 of p: at L_i = 0 it is the paper's model)::

    from scipy.integrate import solve_ivp
    from sbr_codegen.runtime import compiled as g, scipy_face
    rhs = scipy_face.ode(u=[0.5, 0.0], p=g.params(M_R=200.0, L_r=3.0))
    sol = solve_ivp(rhs, (0.0, 1.0), x0, method="Radau", vectorized=True)

``u`` may be a callable ``u(t, x)`` (a closed loop: it receives ``x`` exactly as solve_ivp
passes it, (n,) or (n, k), and returns (2,) or (2, k)); ``d`` may be a callable ``d(t)``.
The input is then continuous in time, not held over a sampling period as in the compiled
rollout. Nothing here imports scipy: the right-hand side is a plain function.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sbr_codegen.runtime import compiled as g

Input = Callable[[float, np.ndarray], np.ndarray] | np.ndarray | list | tuple | None


class RightHandSide:
    """f(t, x) = dynamics(x, u(t, x), p, d(t)) for solve_ivp (see the module docstring).

    Parameters
    ----------
    u : array_like or callable
        The input (2,), or ``u(t, x)``; None for zero.
    p : array_like or None
        The parameters (NP,); None for the nominal ones.
    d : array_like or callable
        The disturbance (3,), or ``d(t)``; None for zero.
    model : str
        The generated model.
    """

    def __init__(self, u: Input, p, d, model: str):
        self.model = model
        m = g.model(model)
        self._f, self._nx = m.dynamics, m.nx
        self.p = np.array(g.NOMINAL if p is None else p, dtype=float)
        m.check_params(self.p, "ode")
        self._u = u if callable(u) else _constant(u, len(g.INPUT_NAMES), "u")
        self._d = d if callable(d) else _constant(d, len(g.DISTURBANCE_NAMES), "d")
        self.closed_loop = callable(u)

    def __repr__(self) -> str:
        kind = "closed loop u(t, x)" if self.closed_loop else f"u = {self._u.tolist()}"
        return f"<sbr_codegen ode: {self.model} model, {kind}>"

    def __call__(self, t: float, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        u = np.asarray(self._u(t, x) if callable(self._u) else self._u, dtype=float)
        d = np.asarray(self._d(t) if callable(self._d) else self._d, dtype=float)
        if x.ndim == 1:
            return self._f(x, u, self.p, d)
        if x.ndim != 2 or x.shape[0] != self._nx:
            raise ValueError(f"ode: x has shape {x.shape}, expected ({self._nx},) or "
                             f"({self._nx}, k)")
        return self._f(x.T, _columns(u), self.p, _columns(d)).T


def _constant(v, n: int, name: str) -> np.ndarray:
    a = np.zeros(n) if v is None else np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"ode: {name} has {a.size} values, expected {n} or a callable")
    return a


def _columns(v: np.ndarray) -> np.ndarray:
    """An input in solve_ivp's layout, (n,) or (n, k), as the batch path wants it."""
    return v.T if v.ndim == 2 else v


def ode(u: Input = None, p=None, d=None, model: str = "paper") -> RightHandSide:
    """Right-hand side f(t, x) for ``scipy.integrate.solve_ivp``.

    Parameters
    ----------
    u : array_like, shape (2,), or callable, optional
        The input [V], constant, or ``u(t, x)`` for a closed loop (default zero).
    p : array_like, shape (NP,), optional
        The parameters (default nominal; a model whose x_dot divides by a constant needs
        it > 0: ValueError naming it).
    d : array_like, shape (3,), or callable, optional
        The disturbance [N], constant or ``d(t)`` (default zero).
    model : str, optional
        The generated model, as in :func:`sbr_codegen.runtime.compiled.model`.

    Returns
    -------
    RightHandSide
        ``f(t, x)``: (n,) for x of shape (n,), (n, k) in one batched call for (n, k), n
        the model's states.
    """
    return RightHandSide(u, p, d, model)
