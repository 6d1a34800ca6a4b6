"""The GOCE designs in the real geomagnetic field (IGRF-14): field error, Monte Carlo, certificates.

Results: docs/results/real_field.md.

    python studies/real_field.py [-o reports/real_field] [--quick]
"""

import sys

from robustmag.studies import script_main
from robustmag.studies.real_field import run

if __name__ == "__main__":
    sys.exit(script_main(run, __doc__, "reports/real_field",
                         "small settings (2 samples, 1 epoch, 5 orbits; a smoke test)"))
