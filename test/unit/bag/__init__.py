"""Tests of robust_planner/bag (the same folder under the package)."""
