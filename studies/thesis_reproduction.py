"""Reproduce the seed thesis's GOCE experiments for both Gamma_bar variants and write a report.

    python studies/thesis_reproduction.py [-o reports/thesis] [--quick]
"""

import argparse
import sys

from robustmag.studies.thesis import run

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out", default="reports/thesis", help="report folder")
    p.add_argument("--quick", action="store_true", help="small settings (6 orbits, 40 samples)")
    a = p.parse_args()
    folder = run(a.out, quick=a.quick)
    print(f"report written to {folder / 'report.md'} (and report.html, results.json)")
    sys.exit(0)
