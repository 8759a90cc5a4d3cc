"""Tests of robust_planner/util (the same folder under the package)."""
