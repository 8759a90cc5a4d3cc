"""Tests of robust_planner/analysis/compare (the same folder under the package)."""
