"""The model's equations, derived symbolically and compiled: the Pontryagin canonical system (pmp), the sensitivity
augmentation, boundary conditions, generated code and its cache, linearisation and modes, rest states, the residual
metric, and sampled profiles of a solution."""
