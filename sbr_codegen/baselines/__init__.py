"""Reference paths beside the product: the plain NumPy closed loop (no generated code),
the per-step Python loop over the generated functions, and the C call-cost bench."""
