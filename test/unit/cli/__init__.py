"""Tests of robust_planner/cli (the same folder under the package)."""
