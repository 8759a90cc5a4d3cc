"""Low-level helpers with no knowledge of planning: bounded text, safe file input, atomic outputs, time budgets, child processes."""
