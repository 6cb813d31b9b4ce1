"""``drake-jump demo efficacy``: the physical demonstration model of the efficacy ratio."""

from __future__ import annotations

import argparse
import math

from drake_jump.demo.jump import sweep
from drake_jump.demo.output import MARKER, markdown_table, write_demo
from drake_jump.util.errors import InputError
from drake_jump.util.files import check_folder_destination, resolved, write_folder_or_recover


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="demonstration models of the seed paper",
        description="Demonstration models (Bobbert 2009).",
    )
    demos = p.add_subparsers(dest="demo", required=True, metavar="DEMO")
    e = demos.add_parser(
        "efficacy",
        help="the spring-and-wire model: jump height and efficacy against wire length",
        description=(
            "Four links like the jumper's, the top one on a vertical rail, a spring at the "
            "knee and a gastrocnemius-like wire: sweep the wire length and write the jump "
            "height, efficacy ratio and energy decomposition at take-off (sweep.md, "
            "sweep.json), a figure of height and efficacy against wire length and stick "
            "diagrams of the best and two worse lengths."
        ),
    )
    e.add_argument(
        "--wire-lengths",
        default=None,
        metavar="L[,L...]",
        help="wire lengths, m, comma-separated ('none' or 'inf': no wire); default: "
        "0.01-0.05 m of slack at release and no wire",
    )
    e.add_argument("--out", required=True, metavar="DIR", help="folder to write")
    e.set_defaults(handler=run)


def parse_lengths(text: str | None) -> list[float] | None:
    if text is None:
        return None
    out = []
    for item in (s.strip() for s in text.split(",") if s.strip()):
        if item.lower() in ("none", "inf"):
            out.append(math.inf)
            continue
        try:
            value = float(item)
        except ValueError:
            raise InputError(f"--wire-lengths: {item!r} is not a number of metres") from None
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"--wire-lengths: {item!r} must be a finite length > 0 m")
        out.append(value)
    if not out:
        raise InputError("--wire-lengths: give at least one length")
    return out


def run(args: argparse.Namespace) -> int:
    lengths = parse_lengths(args.wire_lengths)
    out = resolved(args.out)  # "." has no name for a recovered copy
    check_folder_destination(out, MARKER, "demonstration folder")
    result = sweep(lengths)
    write_folder_or_recover(out, lambda where: write_demo(result, where), "demonstration folder")
    print(markdown_table(result), end="")
    print(f"written to {out}")
    return 0
