"""The corrections experiment's report of a sweep directory (seed 001).

    python experiments/corrections_report.py outputs/corrections_insert_rotate/multirun
    python experiments/corrections_report.py --sensitivity results/corrections_sensitivity

Writes ``corrections_report.md`` / ``.json`` and ``corrections_until_success.png`` there
(:mod:`lfd_torch.policies.corrections_report`) and prints the table; with ``--sensitivity`` also the
one-parameter-at-a-time tables of ``experiment=corrections_sensitivity`` (``sensitivity_report.md`` /
``.json``, ``sensitivity.png``). The experiments' multiruns do this on their own when they end.
"""

from __future__ import annotations

import argparse

from lfd_torch.policies.corrections_report import corrections_report, sensitivity_report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="directory holding results.json files (any depth)")
    ap.add_argument(
        "--sensitivity",
        action="store_true",
        help="also the sensitivity tables (each variant against the reference method)",
    )
    ap.add_argument("--reference", default="corrections_std", help="the sensitivity study's reference method")
    args = ap.parse_args(argv)
    print(corrections_report(args.root))
    if args.sensitivity:
        print(sensitivity_report(args.root, reference=args.reference))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
