"""The poses a ``HybridAStar.plan`` request names, checked: three finite floats, else an
InputError naming the field and the component."""

from __future__ import annotations

import math

from ..errors import InputError, require_finite


def pose_floats(field_name: str, pose) -> tuple[float, float, float]:
    """``pose`` as three finite floats (a tuple of three finite Python floats as it is), else
    InputError naming ``field_name`` and the component (``require_finite``)."""
    if type(pose) is tuple and len(pose) == 3:
        x, y, t = pose
        if type(x) is float and type(y) is float and type(t) is float and math.isfinite(x + y + t):
            return pose
    values = pose_triple(field_name, pose)
    return tuple(require_finite(f"{field_name}.{n}", v) for n, v in zip("xyt", values, strict=True))


def pose_triple(field_name: str, pose) -> tuple:
    """``pose`` as a tuple of three values, else InputError naming ``field_name``."""
    try:
        values = tuple(pose)
    except TypeError:
        raise InputError(field_name, pose, "must be a pose (x, y, theta)") from None
    if len(values) != 3:
        raise InputError(field_name, pose, "must have exactly three numbers x, y, theta")
    return values
