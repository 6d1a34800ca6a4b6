"""Robustness of the GOCE designs over the inertia box: certificates and nonlinear Monte Carlo.

    python studies/robustness.py [-o reports/robustness] [--quick]
"""

import sys

from robustmag.studies import script_main
from robustmag.studies.robustness import run

if __name__ == "__main__":
    sys.exit(script_main(run, __doc__, "reports/robustness", "small settings (8 samples, 2 orbits)"))
