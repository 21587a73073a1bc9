"""The reproduction (`sbr-codegen reproduce`, `simulate`, `sweep`): the paper's cases run on
the compiled closed loop (``cases``), the stability maps over the rider (``sweep``) and
Table 7 measured on one plant (``table7``), judged against the claims of
:mod:`sbr_codegen.studies.claims`."""
