"""The corrections experiment's report of a sweep directory (seed 001).

    python experiments/corrections_report.py outputs/corrections_insert_rotate/multirun

Writes ``corrections_report.md`` / ``.json`` and ``corrections_until_success.png`` there
(:mod:`lfd_torch.policies.corrections_report`) and prints the table. The experiment's multirun does
this on its own when it ends.
"""

from __future__ import annotations

import argparse

from lfd_torch.policies.corrections_report import corrections_report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="directory holding results.json files (any depth)")
    args = ap.parse_args(argv)
    print(corrections_report(args.root))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
