"""``lfd-data``: inspect, import and export LeRobot v3.0 demonstration datasets.

Examples::

    lfd-data inspect path/to/dataset --episodes
    lfd-data import path/to/dataset --map observation.state=joint_positions --map action=action
    lfd-data import path/to/dataset --map-file my_mapping.yaml
    lfd-data export out/peg --synthetic 20 --steps 500 --fps 100
    lfd-data export out/copy --from path/to/dataset --map observation.state=joint_positions
    lfd-data export out/sim --generator my_pkg.demos:make_set --arg num_episodes=10 --arg seed=3

``--map-file`` takes a YAML (Hydra / omegaconf) or JSON file holding ``{dataset_key: field}``.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lfd_torch.data.demonstration import FRAME_FIELDS, DemonstrationSet
from lfd_torch.data.schema import LeRobotFormatError

__all__ = ["CLIError", "main", "summarize_set"]


class CLIError(Exception):
    """A bad command line: :func:`main` prints the message (no traceback) and returns 2."""


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    if not re.fullmatch(r"\s*\+?\d+\s*", text, flags=re.ASCII) or int(text) <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return int(text)


def _episode_list(text: str) -> list[int]:
    """``"0,2,5-9"`` -> ``[0, 2, 5, 6, 7, 8, 9]``: indices >= 0, inclusive ascending ranges, no repeats."""
    out: list[int] = []
    for part in text.split(","):
        ends = part.strip().split("-")
        if len(ends) > 2 or not all(re.fullmatch(r"\d+", e, flags=re.ASCII) for e in ends):
            raise argparse.ArgumentTypeError(
                f"{part!r} is not an episode index or a range A-B of them (e.g. 0,2,5-9)"
            )
        lo, hi = int(ends[0]), int(ends[-1])
        if hi < lo:
            raise argparse.ArgumentTypeError(f"range {part!r} is reversed (did you mean {hi}-{lo}?)")
        for e in range(lo, hi + 1):
            if e in out:
                raise argparse.ArgumentTypeError(f"episode {e} is listed twice in {text!r}")
            out.append(e)
    return out


def _parse_map(entries: Sequence[str] | None, map_file: str | None) -> dict[str, Any] | None:
    mapping: dict[str, Any] = {}
    if map_file:
        path = Path(map_file)
        if path.suffix == ".json":
            mapping.update(json.loads(path.read_text()))
        else:
            from omegaconf import OmegaConf

            loaded = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
            if not isinstance(loaded, dict):
                raise CLIError(f"--map-file {str(path)!r} does not hold a mapping")
            mapping.update(loaded)
    for entry in entries or []:
        key, sep, field = entry.partition("=")
        if not sep:
            raise CLIError(f"--map expects KEY=FIELD, got {entry!r}")
        mapping[key.strip()] = None if field.strip().lower() in ("", "none", "null") else field.strip()
    return mapping or None


def summarize_set(ds: DemonstrationSet) -> str:
    """Text summary of a set: episodes, lengths, fields with shapes, frames, success, tasks."""
    lines = [repr(ds)]
    if len(ds) == 0:
        return lines[0]
    ref = ds[0]
    lens = ds.lengths
    lines.append(
        f"episodes {len(ds)}, frames {ds.num_frames}, length min {int(lens.min())} / "
        f"mean {float(lens.float().mean()):.1f} / max {int(lens.max())}"
    )
    lines.append("fields:")
    lines.append(f"  {'timestamps':<22} {str(ref.timestamps.dtype):<14} (T,)")
    for f in ref.present_fields():
        v = getattr(ref, f)
        shape = "(T, " + ", ".join(map(str, v.shape[1:])) + ")" if v.ndim > 1 else "(T,)"
        lines.append(f"  {f:<22} {str(v.dtype):<14} {shape}")
    for k, v in ref.extras.items():
        shape = "(T, " + ", ".join(map(str, v.shape[1:])) + ")" if v.ndim > 1 else "(T,)"
        lines.append(f"  {'extras.' + k:<22} {str(v.dtype):<14} {shape}")
    frames = [f for f in FRAME_FIELDS if getattr(ref, f) is not None]
    lines.append(f"frames   {frames or 'none'}")
    if ref.phase_names:
        lines.append(f"phases   {list(ref.phase_names)}")
    if ref.success is not None:
        rate = sum(bool(d.success) for d in ds) / len(ds)
        lines.append(f"success  {rate:.0%} of episodes")
    tasks = sorted({d.task for d in ds})
    lines.append(f"tasks    {tasks}")
    return "\n".join(lines)


def _cmd_inspect(args: argparse.Namespace) -> int:
    from lfd_torch.data.inspect import format_summary, inspect_lerobot

    summary = inspect_lerobot(args.root)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary, show_stats=not args.no_stats, show_episodes=args.episodes))
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    from lfd_torch.data.lerobot_import import import_lerobot

    ds = import_lerobot(
        args.root,
        features=_parse_map(args.map, args.map_file),
        episodes=args.episode_list,
        derive_frames=args.derive_frames,
    )
    print(summarize_set(ds))
    return 0


def _load_generator(spec: str, raw_args: Sequence[str] | None) -> DemonstrationSet:
    module_name, sep, func_name = spec.partition(":")
    if not sep or not module_name or not func_name:
        raise CLIError(f"--generator expects MODULE:FUNCTION, got {spec!r}")
    kwargs: dict[str, Any] = {}
    for entry in raw_args or []:
        key, sep, value = entry.partition("=")
        if not sep or not key.strip():
            raise CLIError(f"--arg expects KEY=VALUE, got {entry!r}")
        try:
            kwargs[key.strip()] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kwargs[key.strip()] = value
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise CLIError(f"--generator {spec!r}: cannot import module {module_name!r} ({exc})") from exc
    if not hasattr(module, func_name):
        raise CLIError(f"--generator {spec!r}: module {module_name!r} has no {func_name!r}")
    func = getattr(module, func_name)
    if not callable(func):
        raise CLIError(f"--generator {spec!r} is not callable (it is a {type(func).__name__})")
    ds = func(**kwargs)
    if not isinstance(ds, DemonstrationSet):
        raise CLIError(f"--generator {spec!r} returned a {type(ds).__name__}, not a DemonstrationSet")
    return ds


def _cmd_export(args: argparse.Namespace) -> int:
    from lfd_torch.data.lerobot_export import export_lerobot

    sources = [args.source is not None, args.synthetic is not None, args.generator is not None]
    if sum(sources) != 1:
        raise CLIError("give exactly one of --from DIR, --synthetic N, --generator MODULE:FUNCTION")
    if args.source is not None:
        from lfd_torch.data.lerobot_import import import_lerobot

        ds = import_lerobot(
            args.source,
            features=_parse_map(args.map, args.map_file),
            episodes=args.episode_list,
        )
    elif args.synthetic is not None:
        from lfd_torch.data.synthetic import synthetic_set

        ds = synthetic_set(args.synthetic, args.steps, fps=args.fps, seed=args.seed)
    else:
        ds = _load_generator(args.generator, args.arg)
    root = export_lerobot(
        ds, args.dest, repo_id=args.repo_id, overwrite=args.overwrite, progress=args.progress
    )
    print(summarize_set(ds))
    print(f"wrote LeRobot v3.0 dataset {root} (repo_id {args.repo_id!r})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``lfd-data`` argument parser."""
    p = argparse.ArgumentParser(
        prog="lfd-data", description="Inspect, import and export LeRobot v3.0 datasets."
    )
    sub = p.add_subparsers(dest="command", required=True)

    def add_mapping(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--map", action="append", metavar="KEY=FIELD", help="dataset feature -> container field"
        )
        sp.add_argument("--map-file", help="YAML / JSON file with the feature mapping")
        sp.add_argument(
            "--episodes",
            dest="episode_list",
            type=_episode_list,
            metavar="0,2,5-9",
            help="episode indices to load (ranges inclusive)",
        )

    sp = sub.add_parser("inspect", help="print episodes, features, lengths and stats of a dataset")
    sp.add_argument("root")
    sp.add_argument("--episodes", action="store_true", help="list every episode")
    sp.add_argument("--no-stats", action="store_true", help="do not print stats")
    sp.add_argument("--json", action="store_true", help="machine-readable output")
    sp.set_defaults(func=_cmd_inspect)

    sp = sub.add_parser("import", help="load a dataset into containers and summarise them")
    sp.add_argument("root")
    add_mapping(sp)
    sp.add_argument(
        "--derive-frames",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="derive absent task frames from first / last poses (default: for foreign datasets)",
    )
    sp.set_defaults(func=_cmd_import)

    sp = sub.add_parser("export", help="write a LeRobot v3.0 dataset (re-export a dataset, or generate one)")
    sp.add_argument("dest")
    sp.add_argument("--from", dest="source", metavar="DIR", help="re-export this LeRobot dataset")
    add_mapping(sp)
    sp.add_argument(
        "--synthetic", type=_positive_int, metavar="N", help="export N synthetic peg-in-hole episodes"
    )
    sp.add_argument("--steps", type=_positive_int, default=200, help="steps per synthetic episode")
    sp.add_argument("--fps", type=_positive_float, default=100.0, help="fps of synthetic episodes")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument(
        "--generator", metavar="MODULE:FUNC", help="call FUNC(**args) returning a DemonstrationSet"
    )
    sp.add_argument("--arg", action="append", metavar="KEY=VALUE", help="keyword argument for --generator")
    sp.add_argument("--repo-id", default="local/lfd_torch")
    sp.add_argument("--overwrite", action="store_true", help="replace DEST atomically")
    sp.add_argument("--progress", action="store_true", help="progress bar over episodes")
    sp.set_defaults(func=_cmd_export)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lfd-data`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (CLIError, LeRobotFormatError, FileExistsError, FileNotFoundError, ValueError, TypeError) as exc:
        print(f"lfd-data {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
