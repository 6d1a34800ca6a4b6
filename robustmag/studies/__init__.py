"""Studies: each module has ``run(out_dir, quick=False) -> Path`` of the report folder.

``studies/NAME.py`` at the top of the repository are thin scripts around :func:`script_main`;
the CLI runs the same functions (``robustmag study NAME``).
"""

from __future__ import annotations

import argparse


def script_main(run, doc: str, default_out: str, quick_help: str, argv=None) -> int:
    """Command-line entry of a study script: ``-o DIR`` and ``--quick``; prints the report path."""
    p = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    p.add_argument("-o", "--out", default=default_out, help="report folder")
    p.add_argument("--quick", action="store_true", help=quick_help)
    a = p.parse_args(argv)
    folder = run(a.out, quick=a.quick)
    print(f"report written to {folder / 'report.md'} (and report.html, results.json)")
    return 0
