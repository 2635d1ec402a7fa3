"""The one check behind every parameter validation: a message naming the key and the allowed values."""

from __future__ import annotations

from typing import Any


def require(
    ok: bool, key: str, allowed: str, value: Any, error: type[ValueError] = ValueError
) -> None:
    """Raise ``error("<key> must be <allowed>, got <value!r>")`` unless ``ok``."""
    if not ok:
        raise error(f"{key} must be {allowed}, got {value!r}")
