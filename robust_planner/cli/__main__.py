"""``python -m robust_planner.cli``."""
import sys

from . import main

sys.exit(main())
