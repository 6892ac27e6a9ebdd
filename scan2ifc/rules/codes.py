"""Limit sets of stair codes, read from data files in ``templates/codes/``.

Each file is JSON::

    {"id": "din18065-general", "title": "...", "source": "<the standard, edition>",
     "rules": [{"id": "riser_height", "check": "riser_height",
                "min": 0.14, "max": 0.19, "unit": "m",
                "clause": "DIN 18065:2020-08, Table 1, ..."}, ...]}

``check`` names the rule function in :data:`scan2ifc.rules.registry.CHECKS`; ``min``,
``max`` and ``ideal`` form its :class:`~scan2ifc.rules.result.Limit` (lengths in
metres, angles in degrees, counts unitless); any other key is passed to the
rule function as a keyword argument (``offset`` of the tread count, ...).
Adding a code is adding a file; no Python changes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from ..errors import ReadError
from .registry import CHECKS
from .result import Limit

CODES_DIR = Path(__file__).resolve().parent.parent / "templates" / "codes"

_RESERVED = {"id", "check", "min", "max", "ideal", "unit", "clause", "text"}


@dataclass(frozen=True)
class CodeRule:
    """One rule of a code: which check, against which limit, from which clause."""

    id: str
    check: str
    limit: Limit
    unit: str
    clause: str
    text: str = ""
    options: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class CodeSet:
    """A stair code's limit set (one data file)."""

    id: str
    title: str
    source: str
    rules: tuple[CodeRule, ...]
    path: str = ""


def available_codes() -> list[str]:
    """Names of the codes shipped in ``templates/codes`` (``"model"`` included)."""
    return sorted(p.stem for p in CODES_DIR.glob("*.json"))


def load_code(code: str | os.PathLike) -> CodeSet:
    """Load a code by name (``"din18065-general"``) or from a JSON file path.

    Raises
    ------
    ReadError
        When the name is unknown or the file is not a valid code file.
    """
    path = Path(code)
    if path.suffix.lower() != ".json" and not path.is_file():
        path = CODES_DIR / f"{code}.json"
        if not path.is_file():
            raise ReadError(
                f"{code}: unknown stair code; choose one of {', '.join(available_codes())} or give a .json file"
            )
    return _load(str(path.resolve()))


@lru_cache(maxsize=64)
def _load(path: str) -> CodeSet:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ReadError(f"{path}: cannot read the code file ({exc})") from None
    try:
        code_id = str(data["id"])
        rules = []
        for entry in data["rules"]:
            check = entry["check"]
            if check not in CHECKS:
                raise ReadError(
                    f"{path}: rule {entry.get('id')!r} names the unknown check {check!r}; "
                    f"known checks: {', '.join(sorted(CHECKS))}"
                )
            if not entry.get("clause"):
                raise ReadError(f"{path}: rule {entry.get('id')!r} does not name its source clause")
            rules.append(
                CodeRule(
                    id=str(entry["id"]),
                    check=check,
                    limit=Limit(entry.get("min"), entry.get("max"), entry.get("ideal")),
                    unit=str(entry.get("unit", "m")),
                    clause=str(entry["clause"]),
                    text=str(entry.get("text", "")),
                    options={k: v for k, v in entry.items() if k not in _RESERVED},
                )
            )
        return CodeSet(code_id, str(data.get("title", code_id)), str(data.get("source", "")), tuple(rules), path)
    except (KeyError, TypeError) as exc:
        raise ReadError(f"{path}: not a stair code file (missing {exc})") from None
