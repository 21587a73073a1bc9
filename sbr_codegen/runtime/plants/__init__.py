"""Plants: whatever advances the true state one controller period, given the voltages held
over it (zero-order hold), the plant's parameters and the disturbance.

The compiled rollout (``runtime/csrc/rollout.c``) never knows which plant it drives: it calls
the plant through a C function pointer once per substep of each period. A plant is chosen by
name (``[simulation] model`` of a scenario, ``--model`` on the commands) from
:data:`REGISTRY`. Today every plant is a generated model (:mod:`.generated`: the paper's
Newtonian model and the independent Lagrangian ones, each through its generated
``<prefix>_rk4_step``); a physics engine plugs in behind the same interface. The controllers
and the EKF always run on the paper's model, whatever the plant.
"""

from __future__ import annotations

from sbr_codegen.runtime.manifest import MODELS

#: The plant registry: every plant a scenario can name (the paper's model first).
REGISTRY: tuple[str, ...] = MODELS

__all__ = ["REGISTRY"]
