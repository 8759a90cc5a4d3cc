"""Tests of robust_planner/methods (the same folder under the package)."""
