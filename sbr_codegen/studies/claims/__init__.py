"""The paper's claims as one typed model, and the one rule that judges them.

- :mod:`.paper`: :class:`Paper` (a case file's ``[paper]`` table, typed and validated), the
  kind of every claim, the paper's controller pair and the Fig 29 grid;
- :mod:`.rules`: :data:`FACTOR`, :func:`agrees` (the only judge of "reproduced") and
  :class:`Verdict`;
- :mod:`.catalog`: every claim measured on closed-loop runs (what the calibration fits and
  classifies).

The reproduction (:mod:`sbr_codegen.studies.reproduce`) and the calibration
(:mod:`sbr_codegen.studies.calibration`) both judge through :func:`agrees`.
"""

from sbr_codegen.studies.claims.paper import FIG29, PAIR, Paper, kind_of, paper_of
from sbr_codegen.studies.claims.rules import FACTOR, TABLE7_SCALE, Verdict, agrees, judge

__all__ = ["FACTOR", "FIG29", "PAIR", "TABLE7_SCALE", "Paper", "Verdict", "agrees", "judge",
           "kind_of", "paper_of"]
