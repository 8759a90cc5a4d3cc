"""Solution methods: collocation of the canonical system (solver), the direct, minimax and minimum-time methods,
joint limits, input shapers, evaluation over a parameter range, the duration search and spec mode."""
