"""The bench (`sbr-codegen bench`): speed and memory, measured here and now, side by side
with the baselines (:mod:`sbr_codegen.baselines`) and returned as ratios to the targets,
never asserted. ``suite`` runs every figure; ``call_costs`` (C loop over each generated
function, ``c/bench_calls.c``), ``face_costs`` (the compiled NumPy face beside lambdify and
CasADi Functions), ``controllers`` (each controller's period), ``convergence`` (the substep
study behind defaults.toml) and ``firmware`` (the exported controller: size, stack, ns per
step, its closed loop through ``c/esmc_loop.c``) are its parts. The bench imports the
runtime, the baselines and (lazily) the code generators; nothing above it."""
