"""SymPy -> CasADi translation, function assembly, C emission and compilation."""
