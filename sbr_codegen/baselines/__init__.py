"""Reference paths beside the product, independent of the compiled closed loop: the plain
NumPy loop (lambdify, no generated code) and the per-step Python loop over the generated
functions. Tests check the product against them; the bench times them side by side."""
