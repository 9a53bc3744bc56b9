"""What the header and the parameters say of the box, its periodicity and the units."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._files import (
    _flag,
)
from ._settings import (
    PERIODIC_FLAGS,
)


def _box(header: dict[str, Any], path: str) -> NDArray[np.float64] | None:
    """BoxSize as three lengths (a scalar on every axis), or None when absent or all 0."""
    if "BoxSize" not in header:
        return None
    value = header["BoxSize"]
    try:
        lengths = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        lengths = np.empty(0)
    if lengths.size == 1:
        lengths = np.full(3, lengths[0])
    if lengths.shape != (3,) or not (np.all(np.isfinite(lengths)) and np.all(lengths >= 0)):
        raise ValueError(
            f"`Header` attribute `BoxSize` of {path!r} must be one length or three, finite and >= 0, "
            f"got {value!r}"
        )
    if not np.any(lengths > 0):
        return None
    return lengths


def _periodic(header: dict[str, Any], extra: dict[str, dict[str, Any]]) -> bool | None:
    groups = {"Header": header, **extra}
    for group, name in PERIODIC_FLAGS:
        if name in groups.get(group, {}):
            flag = _flag(groups[group][name])
            if flag is not None:
                return flag
    return None


def _unit_system(header: dict[str, Any], extra: dict[str, dict[str, Any]]) -> dict[str, Any]:
    if "Units" in extra:
        return dict(extra["Units"])
    system: dict[str, Any] = {}
    for attributes in (header, extra.get("Parameters", {})):
        for name, value in attributes.items():
            if name.startswith("Unit"):
                system.setdefault(name, value)
    return system
