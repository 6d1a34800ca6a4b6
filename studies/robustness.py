"""Robustness of the GOCE designs over the inertia box: certificates and nonlinear Monte Carlo.

    python studies/robustness.py [-o reports/robustness] [--quick]
"""

import argparse

from robustmag.studies.robustness import run

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out", default="reports/robustness", help="report folder")
    p.add_argument("--quick", action="store_true", help="small settings (8 samples, 2 orbits)")
    a = p.parse_args()
    folder = run(a.out, quick=a.quick)
    print(f"report written to {folder / 'report.md'} (and report.html, results.json)")
