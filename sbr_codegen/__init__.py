"""sbr-codegen: derive, generate and simulate a rider-carrying self-balancing robot.

Layers (derive -> generate -> run): ``derivation/`` (SymPy, the math once),
``generated/`` (CasADi-emitted C, committed), ``sbr_codegen`` (the thin runtime + CLI).
"""

__version__ = "0.1.0"
