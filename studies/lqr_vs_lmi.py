"""Constant, averaged and periodic GOCE designs, scored on the worst case over the inertia box
against the LP bound of what any controller can do.

    python studies/lqr_vs_lmi.py [-o reports/lqr_vs_lmi] [--quick]
"""

import sys

from robustmag.studies import script_main
from robustmag.studies.lqr_vs_lmi import run

if __name__ == "__main__":
    sys.exit(script_main(run, __doc__, "reports/lqr_vs_lmi", "small settings (8 samples, 4 orbits)"))
