"""The run's parameters as an MCAP metadata record, so a recording says what produced it.

Name `piston_vib.params`; a map of strings (what MCAP metadata holds): every physical
parameter under its canonical name (piston_vib_core.params.PARAM_SPECS) as JSON (a number,
a string, or null for "derived"), plus `model`, `source` (who wrote it: the dynamics node or
`piston-vib replay`) and `valid_from_ns` (log time from which it applies). The dynamics node
writes one when recording starts and another after each accepted runtime change; replay
writes one. Readers (`piston-vib export`) take every record in file order.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from piston_vib_core.params import PARAM_NAMES, PistonParams

PARAMS_METADATA = "piston_vib.params"
_META_KEYS = ("model", "source", "valid_from_ns")


def params_metadata(params: PistonParams, model: str, source: str, valid_from_ns: int = 0) -> dict[str, str]:
    """The record's map for `params` solved with `model`."""
    out = {"model": model, "source": source, "valid_from_ns": str(int(valid_from_ns))}
    out.update({name: json.dumps(value) for name, value in params.to_dict().items()})
    return out


@dataclass
class RunParams:
    """One `piston_vib.params` record, decoded."""

    model: str
    source: str
    valid_from_ns: int
    values: dict[str, Any]  # parameter name -> float, int, str, bool or None


def parse_params_metadata(record: Mapping[str, str]) -> RunParams:
    """Decode a record's map (raises ValueError naming a value that is not JSON)."""
    values: dict[str, Any] = {}
    for key, text in record.items():
        if key in _META_KEYS:
            continue
        try:
            values[key] = json.loads(text)
        except json.JSONDecodeError:
            raise ValueError(f"{PARAMS_METADATA}: value of {key!r} is not JSON: {text!r}") from None
    ordered = {k: values.pop(k) for k in PARAM_NAMES if k in values}
    ordered.update(values)  # names this version does not know, kept as recorded
    try:
        since = int(record.get("valid_from_ns", "0"))
    except ValueError:
        since = 0
    return RunParams(record.get("model", ""), record.get("source", ""), since, ordered)
