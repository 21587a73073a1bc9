"""The generated model for python-control (optional extra ``[control]``).

``linearize(x0, u0, p)`` is a :class:`control.StateSpace` built from the generated
Jacobians (``<model>_dynamics_jacobians``: exact derivatives of Eqs 52, 53, 58, no finite
differences), with the states, inputs and outputs named as the generated code names
them; ``nonlinear_system(p)`` is a :class:`control.NonlinearIOSystem` around the
generated dynamics. ``control.lqr``, ``control.input_output_response``, pole-zero maps
and the rest then work on this model directly (``model="paper_inductance"``: eight states,
the currents last, at an L_i > 0 of p)::

    import control
    from sbr_codegen.runtime import compiled as g, control_face
    lin = control_face.linearize(np.zeros(6), np.zeros(2), g.params(M_R=200.0, L_r=3.0))
    K, _, _ = control.lqr(lin, np.eye(6), np.eye(2))

python-control is imported when one of these is called, never at import.
"""

from __future__ import annotations

import numpy as np

from sbr_codegen.runtime import compiled as g


def _control():
    try:
        import control
    except ImportError:
        raise ImportError("python-control is not installed: pip install 'sbr-codegen[control]' "
                          "(or pip install control)") from None
    return control


def linearize(x0, u0, p, model: str = "paper"):
    """StateSpace dx' = A dx + B du, y = x, about (x0, u0) with no disturbance (d = 0):
    A = df/dx, B = df/du of the generated ``model`` at one point.

    Parameters
    ----------
    x0 : array_like, shape (n,)
        The state to linearise about (the model's n states).
    u0 : array_like, shape (2,)
        The input to linearise about [V].
    p : array_like, shape (NP,)
        The parameters (``compiled.params(...)``).
    model : str, optional
        The generated model (default "paper").

    Returns
    -------
    control.StateSpace
        States, inputs and outputs named as the generated code names them (ValueError
        for a batch of points).
    """
    ct = _control()
    gm = g.model(model)
    gm.check_params(p, "linearize")
    A, B, _ = gm.dynamics_jacobians(x0, u0, p, np.zeros(len(g.DISTURBANCE_NAMES)))
    if A.ndim != 2:
        raise ValueError(f"linearize: x0, u0 and p must be one point each, got a batch of "
                         f"{A.shape[0]}")
    n, m = B.shape
    return ct.ss(A, B, np.eye(n), np.zeros((n, m)), states=list(gm.state_names),
                 inputs=list(g.INPUT_NAMES), outputs=list(gm.state_names),
                 name=f"sbr_{model}_linear")


def nonlinear_system(p, model: str = "paper", d=None):
    """NonlinearIOSystem dx/dt = dynamics(x, u, p, d), y = x, of the generated ``model``.

    ``p`` and ``d`` (zero if None) are the system's default ``params`` {"p": ..., "d": ...};
    ``params=`` of python-control's simulation functions overrides them per run.

    Parameters
    ----------
    p : array_like, shape (NP,)
        The parameters.
    model : str, optional
        The generated model (default "paper").
    d : array_like, shape (3,), optional
        The disturbance forces [N] (default zero).

    Returns
    -------
    control.NonlinearIOSystem
        dx/dt of the compiled ``dynamics``, y = x.
    """
    ct = _control()
    gm = g.model(model)
    gm.check_params(p, "nonlinear_system")
    f = gm.dynamics
    d = np.zeros(len(g.DISTURBANCE_NAMES)) if d is None else d

    def update(t, x, u, params):
        return f(x, u, params["p"], params["d"])

    return ct.nlsys(update, None, states=list(gm.state_names), inputs=list(g.INPUT_NAMES),
                    outputs=list(gm.state_names), name=f"sbr_{model}",
                    params={"p": np.array(p, dtype=float), "d": np.array(d, dtype=float)})
