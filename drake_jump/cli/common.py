"""Arguments and output helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import MUSCLE_NAMES, read_yaml
from drake_jump.util.errors import DrakeJumpError, InputError

PUBLISHED_RUN_A_SWITCH_TIMES = (0.111, 0.109, 0.098, 0.101, 0.096, 0.088)
"""s, SOL..HAM: the switch times of the published run A (the default of ``simulate``)."""


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """--model, --posture, --initial-state, --ramp-rate."""
    parser.add_argument(
        "--model",
        default="revised",
        metavar="NAME|PATH",
        help="parameter set: revised (default), original, or a YAML file in the same schema",
    )
    parser.add_argument(
        "--posture",
        default=None,
        metavar="NAME",
        help="named start posture of the parameter set (default: its default posture)",
    )
    parser.add_argument(
        "--initial-state",
        default=None,
        metavar="FILE",
        help="YAML with posture_phi, stim0, lce_rel0, gamma0 (default: equilibrium of the posture)",
    )
    parser.add_argument(
        "--ramp-rate",
        default="inf",
        metavar="R|inf",
        type=parse_ramp_rate,
        help="STIM rise rate after the switch, 1/s (default inf: instant)",
    )


def add_manipulation_argument(parser: argparse.ArgumentParser) -> None:
    """--manipulation TEXT (repeatable): the strings of :mod:`drake_jump.model.manipulations`."""
    parser.add_argument(
        "--manipulation",
        action="append",
        default=[],
        metavar="TEXT",
        help="manipulate the model, repeatable, applied to a copy and recorded: "
        "strengthen:MUSCLES:F, tendon-compliance:MUSCLES:F, monoarticular-gas, "
        "posture:NAME|P1,P2,P3,P4|depth=D, ramp-rate:R, one-leg, set:PATH=VALUE, "
        "scale:PATH=F (MUSCLES: e.g. VAS,RF or ALL)",
    )


def manipulated_model(args: argparse.Namespace):
    """(Model, start posture, ramp rate) from --model, --manipulation, --posture, --ramp-rate.

    ``--posture NAME`` with manipulations counts as ``posture:NAME`` (so that
    ``monoarticular-gas`` freezes GAS at the actual start posture); a posture or ramp
    rate given both ways is an InputError, as is a posture manipulation together with
    --initial-state (which has its own posture).
    """
    from drake_jump.model.manipulations import apply_manipulations, normalise_manipulations
    from drake_jump.model.params import load_parameters
    from drake_jump.sim.simulation import Model

    strings = list(getattr(args, "manipulation", None) or [])
    parameters = load_parameters(args.model)
    if not strings:
        return Model(parameters), args.posture, args.ramp_rate
    kinds = [s.split(":", 1)[0] for s in normalise_manipulations(strings)]
    if args.posture is not None:
        if "posture" in kinds:
            raise InputError("give the start posture by --posture or by posture:, not both")
        strings.insert(0, f"posture:{args.posture}")
        kinds.insert(0, "posture")
    if getattr(args, "initial_state", None) is not None and "posture" in kinds:
        raise InputError("--initial-state has its own posture: drop the posture manipulation")
    applied = apply_manipulations(parameters, strings)
    ramp_rate = args.ramp_rate
    if "ramp-rate" in kinds:
        if math.isfinite(args.ramp_rate):
            raise InputError("give the ramp rate by --ramp-rate or by ramp-rate:, not both")
        ramp_rate = applied.settings.ramp_rate
    return applied.model(), applied.settings.posture_name, ramp_rate


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json",
        default=None,
        metavar="PATH|-",
        help="write the result as JSON to PATH, or to standard output with -",
    )


def parse_ramp_rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or inf, got {text!r}") from None
    if math.isnan(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 or inf, got {text!r}")
    return value


def parse_switch_times(text: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(MUSCLE_NAMES):
        raise argparse.ArgumentTypeError(
            f"expected 6 comma-separated times T_SOL,T_GAS,T_VAS,T_RF,T_GLU,T_HAM, got {len(parts)}"
        )
    values = []
    for name, p in zip(MUSCLE_NAMES, parts, strict=True):
        try:
            v = float(p)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"switch time of {name}: {p!r} is not a number"
            ) from None
        if not math.isfinite(v) or v < 0:
            raise argparse.ArgumentTypeError(
                f"switch time of {name}: must be finite and >= 0, got {p}"
            )
        values.append(v)
    return values


def load_initial_state(path: str | None) -> InitialState | None:
    """An explicit initial state from a YAML file, or None."""
    if path is None:
        return None
    try:
        data = read_yaml(path, "initial-state file")
    except DrakeJumpError as err:
        raise InputError(str(err)) from None
    return InitialState.from_mapping(data, where=str(path))


def to_jsonable(value: Any) -> Any:
    """Numbers, arrays and mappings as JSON-ready values (inf/nan as strings)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(value, np.integer):
        return int(value)
    return value


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and a rename: never half-written."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a file path")
    if not path.parent.exists():
        raise InputError(f"{path.parent}: folder does not exist")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a result file is for sharing
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def emit_json(data: Any, destination: str | None) -> None:
    """Write ``data`` as JSON to a path, or to stdout for ``-``."""
    if destination is None:
        return
    text = json.dumps(to_jsonable(data), indent=2) + "\n"
    if destination == "-":
        sys.stdout.write(text)
    else:
        atomic_write_text(destination, text)


def format_summary(summary: dict[str, Any]) -> str:
    """A readable multi-line summary of a jump."""
    s = summary
    angles = ", ".join(f"{k} {v:.1f} deg" for k, v in s["takeoff_joint_angles_deg"].items())
    velocity = (
        f"({s['takeoff_horizontal_velocity_m_s']:+.3f}, {s['takeoff_vertical_velocity_m_s']:+.4f})"
    )

    def row(label: str, key: str, fmt: str) -> str:
        return f"{label:20s}" + "".join(format(s[key][m], fmt) for m in MUSCLE_NAMES)

    lines = [
        f"model {s['model']}  (drake_jump {s['version']})",
        f"apex height         {s['apex_height_m']:.4f} m   "
        f"(initial CM {s['initial_cm_height_m']:.4f} m, rise {s['rise_m']:.4f} m)",
        f"take-off            t = {s['takeoff_time_s']:.4f} s, "
        f"CM {s['takeoff_cm_height_m']:.4f} m, v = {velocity} m/s",
        f"take-off angles     {angles}",
        f"peak vertical GRF   {s['peak_vertical_grf_N']:.0f} N "
        f"({s['peak_vertical_grf_body_weights']:.2f} BW)",
        " " * 20 + "".join(f"{m:>8}" for m in MUSCLE_NAMES) + "   total",
        row("switch time (s)", "switch_times_s", "8.4f"),
        row("STIM0", "stim0", "8.4f"),
        row("MTC work (J)", "mtc_work_J", "8.2f") + f"{s['total_mtc_work_J']:8.2f}",
        row("CE work (J)", "ce_work_J", "8.2f") + f"{sum(s['ce_work_J'].values()):8.2f}",
        f"efficacy ratio      {s['efficacy_ratio']:.4f}   (energy balance residual "
        f"{s['energy_balance_residual_J']:.2g} J)",
    ]
    if s.get("manipulations"):
        lines.insert(1, f"manipulations       {', '.join(s['manipulations'])}")
    return "\n".join(lines)
