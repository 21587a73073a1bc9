"""One simulated run as the command line, the studies and the reports see it
(:func:`sbr_codegen.runtime.sim.simulate` returns it; the baselines build the same)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g


@dataclass
class Run:
    """One simulated run; arrays end where the run fell and never contain NaN.

    Parameters
    ----------
    controller : str
        The controller that ran (ESMC, SMC, LQR, ELQR, ...).
    t : numpy.ndarray, shape (n + 1,)
        Sample times [s].
    x : numpy.ndarray, shape (n + 1, 6)
        The true states.
    u : numpy.ndarray, shape (n, 2)
        v_theta, v_delta [V], each held over [t_k, t_k+1).
    S : numpy.ndarray, shape (n, 2)
        The law's two diagnostics (SMC: the sliding surfaces).
    estimate : numpy.ndarray, shape (n + 1, 2)
        The EKF's (M_R, L_r).
    ref : numpy.ndarray, shape (n, 6)
        The reference of every period.
    fell_at : float or None
        When the run fell [s] (None: it completed the duration).
    sensors : str, optional
        The sensor set the EKF read (``full_state``: y = x, the controller on y; any other:
        the controller on the EKF's estimate).
    xhat : numpy.ndarray, shape (n, nxa), optional
        A sensor set's run: the EKF's posterior of every period, the estimate the
        controller acted on (x, M_R, L_r, and the bias states when estimated).
    z : numpy.ndarray, shape (n, m), optional
        A sensor set's run: the reading that reached the EKF each period in the raw unit of
        each channel (an encoder in whole counts), 0 where none did (``z_valid``).
    z_valid : numpy.ndarray of bool, shape (n, m), optional
        Where a reading arrived (False: lost, or not yet arrived under a delay: skipped).
    """

    controller: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    S: np.ndarray
    estimate: np.ndarray
    ref: np.ndarray
    fell_at: float | None
    sensors: str = "full_state"
    xhat: np.ndarray | None = None
    z: np.ndarray | None = None
    z_valid: np.ndarray | None = None

    @property
    def skipped(self) -> int:
        """The readings the EKF skipped (lost or not yet arrived), over every channel."""
        return 0 if self.z_valid is None else int((~self.z_valid).sum())

    def __repr__(self) -> str:
        end = "upright" if self.fell_at is None else f"fell at {self.fell_at:.3f} s"
        return (f"Run({self.controller}, {len(self.t)} samples over {self.t[-1]:.3f} s, {end}, "
                f"M_R_hat {self.estimate[-1, 0]:.1f} kg, L_r_hat {self.estimate[-1, 1]:.2f} m)")

    def to_dataframe(self):
        """The run as a table. Needs pandas, which sbr-codegen does not depend on.

        Returns
        -------
        pandas.DataFrame
            Indexed by t [s]: the states, u, S and the reference (held over
            [t_k, t_k+1): NaN at the last sample), the EKF estimate.
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Run.to_dataframe needs pandas (pip install pandas)") from None
        held = np.full((len(self.t), 10), np.nan)
        held[:-1] = np.c_[self.u, self.S, self.ref]
        cols = [*g.STATE_NAMES, *g.INPUT_NAMES, "S_theta", "S_delta", *g.REFERENCE_NAMES,
                "M_R_hat", "L_r_hat"]
        return pd.DataFrame(np.c_[self.x, held, self.estimate], columns=cols,
                            index=pd.Index(self.t, name="t"))
