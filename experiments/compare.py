"""Aggregate a sweep's (or any directory's) runs into one markdown table and a CSV.

    python experiments/compare.py outputs/two_phase_vs_tpgmm/multirun [--out DIR]

Reads every ``results.json`` below the directory, writes ``comparison.md`` and ``comparison.csv``
(means and spread over seeds, sample sizes, failure reasons, seed 000's Tables 1-2 beside ours) and
prints the table. Multiruns do this on their own when they end.
"""

from __future__ import annotations

import argparse

from lfd_torch.eval.compare import compare_dir


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="directory holding results.json files (any depth)")
    ap.add_argument("--out", default=None, help="where comparison.md / .csv go (default: root)")
    args = ap.parse_args(argv)
    md, rows = compare_dir(args.root, args.out)
    if not rows:
        print(f"no results.json with episodes below {args.root}")
        return 1
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
