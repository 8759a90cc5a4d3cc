"""Tests of robust_planner/analysis (the same folder under the package)."""
