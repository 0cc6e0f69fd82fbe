"""The inputs of a rollout a task starts: the composed config as plain containers and the CPG
parameters, a best_params.yaml (``params_file``) on top, checked before any work.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import yaml

from morti_lab.config import ConfigError, RangeError, build, to_container
from morti_lab.cpg.params import CpgParams
from morti_lab.registry import did_you_mean


def load_params_file(path: str | Path) -> dict[str, float]:
    """The parameters of a best_params.yaml (keys = ``params`` names), checked: the file is a
    YAML mapping of known parameter names to finite numbers inside their ranges. A
    :class:`ValueError` names the file and, where it applies, the key (never its content)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        values = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise ValueError(f"{path}: not a YAML file of parameters") from None
    if not isinstance(values, dict) or not values:
        raise ValueError(f"{path}: not a mapping of params.* names to values")
    known = [f.name for f in dataclasses.fields(CpgParams)]
    for key, value in values.items():
        if key not in known:
            raise ValueError(f"{path}: unknown parameter {str(key)[:40]!r}"
                             f"{did_you_mean(str(key), known)}; known: {', '.join(known)}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            raise ValueError(f"{path}: {key} is not a finite number")
    try:
        build(CpgParams, values, "params")
    except ConfigError as error:
        raise ValueError(f"{path}: {error}") from None
    return {str(k): float(v) for k, v in values.items()}


def check_params_file(options: Any) -> None:
    """Raise :class:`RangeError` for ``options.params_file`` unless :func:`load_params_file`
    accepts it (a task's options call it, so a bad file stops before any work)."""
    if options.params_file is not None:
        try:
            load_params_file(options.params_file)
        except ValueError as error:
            message = str(error).removeprefix(f"{Path(options.params_file)}: ")
            raise RangeError("params_file", options.params_file, message) from None


def rollout_inputs(cfg: Any, params_file: str | None) -> tuple[dict[str, Any], dict[str, float]]:
    """The plain-dict config (without ``hydra``) and its parameters, ``params_file`` on top."""
    plain = {k: v for k, v in to_container(cfg).items() if k != "hydra"}
    params = dict(plain["params"])
    if params_file:
        params.update(load_params_file(params_file))
    return plain, params
