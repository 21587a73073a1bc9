"""sbr-codegen: derive, generate and simulate a rider-carrying self-balancing robot.

Rooms, in the order the work flows (each imports only those before it):
``derivation/`` (SymPy, the math once) -> ``codegen`` (CasADi C into ``generated/``) ->
``runtime`` (NumPy + ctypes over the compiled code, never SymPy) and ``baselines`` ->
``studies`` (compute data) -> ``report`` (figures, files, markdown) -> ``cli``.
"""

__version__ = "0.1.0"
