"""Studies: compute and return typed results, write nothing.

Four rooms: ``claims/`` (the paper's numbers as one typed model and the one rule that
judges them), ``reproduce/`` (the seven cases, the Fig 29 sweep, Table 7 measured),
``calibration/`` (fitting the settings the paper leaves open to its numbers) and
``audit`` (the paper's model against the independent Lagrangian model). A study imports
the runtime, the baselines and the bench, never the report or the command line.
"""
