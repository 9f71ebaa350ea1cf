"""The units of message fields, read from the ``[unit]`` of each field's comment.

The tirebench ``.msg`` files (``tirebench_msgs/msg/*.msg``, stored in every bag as the
schema text) state each field's unit in its comment: ``float64 tire_speed  # ω1 [rad/s]``;
``-`` is dimensionless, no bracket means none given (counts, flags, identities).  Kept
apart from :mod:`.dataframes` so that the analysis report reads units without pandas.
"""

from __future__ import annotations

import re

_FIELD_LINE = re.compile(
    r"^\s*([A-Za-z0-9_/]+(?:\[\d*\])?)\s+([A-Za-z_][A-Za-z0-9_]*)\s*(?:#(.*))?$"
)
_UNIT = re.compile(r"\[([^\]\s][^\]]*)\]")


def definition_units(definition: str) -> dict[str, str]:
    """Field name → unit of the top-level message of a ``ros2msg`` schema text.

    The unit is the first ``[...]`` in the field's comment (``# omega1 ... [rad/s]``);
    constants (``NAME=value``) and the dependencies after the first ``===`` line are
    skipped.
    """
    units: dict[str, str] = {}
    for line in definition.splitlines():
        if line.startswith("==="):
            break
        if "=" in line.split("#", 1)[0]:
            continue  # a constant
        match = _FIELD_LINE.match(line)
        if not match:
            continue
        comment = match.group(3) or ""
        unit = _UNIT.search(comment)
        units[match.group(2)] = unit.group(1).strip() if unit else ""
    return units
