"""Tests of robust_planner/models (the same folder under the package)."""
