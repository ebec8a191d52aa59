"""Typed configuration records whose fields carry their ROS parameter description and range.

Cores take a frozen dataclass of SI values; the node shell declares one ROS parameter per field
(``agv_common.ros.declare_config``) with a descriptor built from the field's metadata, so a params
YAML, the declared ranges and the core's defaults can never drift apart.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import Field
from typing import Any, ClassVar, Protocol, TypeVar

from agv_common.errors import ConfigError

__all__ = [
    'DataclassInstance',
    'ParamSpec',
    'check_keys',
    'param',
    'params_file_view',
    'replace_dotted',
    'spec_of',
    'validate',
]


class DataclassInstance(Protocol):
    """Any dataclass record (what ``dataclasses.fields`` and ``replace`` take)."""

    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]


T = TypeVar('T', bound=DataclassInstance)


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """What the node shell needs to declare a field as a parameter."""

    description: str
    lo: float | None = None
    hi: float | None = None
    live: bool = False  # a running node applies a change; every other parameter is read-only
    urdf: bool = False  # the default is the cart's URDF (agv_description); params files omit it


def param(
    default: Any,
    description: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    live: bool = False,
    urdf: bool = False,
) -> Any:
    """A dataclass field with a default, a description (with its unit) and an inclusive range.

    ``live`` marks what a running node takes from ``set_parameters`` (its node applies the new
    record in an on-set callback); every other parameter is declared read-only, so a change that
    would be ignored is refused instead. ``urdf`` marks a default read from the cart's robot
    description: the shipped params files leave it out, so the URDF stays the one place it is
    written (``params_file_view``).
    """
    meta = {'param': ParamSpec(description, lo, hi, live, urdf)}
    if isinstance(default, list | dict):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def spec_of(f: Field[Any]) -> ParamSpec:
    return f.metadata.get('param', ParamSpec(f.name))


def validate(cfg: T) -> T:
    """Check every numeric field is finite and inside its declared range; raise ConfigError."""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        spec = spec_of(f)
        values = value if isinstance(value, list | tuple) else [value]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float):
                continue
            if not math.isfinite(v):
                msg = f'{type(cfg).__name__}.{f.name} must be finite, got {v!r}'
                raise ConfigError(msg)
            if (spec.lo is not None and v < spec.lo) or (spec.hi is not None and v > spec.hi):
                msg = (
                    f'{type(cfg).__name__}.{f.name} = {v!r} is outside '
                    f'[{spec.lo}, {spec.hi}] ({spec.description})'
                )
                raise ConfigError(msg)
    return cfg


def replace_dotted(cfg: T, values: dict[str, Any]) -> T:
    """``cfg`` with the fields named by dotted parameter names (``servo.kp``) replaced, nested
    records included, then validated; ConfigError for a name that is no field."""
    own: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    names = {f.name for f in dataclasses.fields(cfg)}
    for name, value in values.items():
        head, _, rest = name.partition('.')
        if head not in names:
            msg = f'{type(cfg).__name__} has no parameter {name!r}'
            raise ConfigError(msg)
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            own[head] = list(value) if isinstance(value, list | tuple) else value
    for head, sub in nested.items():
        own[head] = replace_dotted(getattr(cfg, head), sub)
    return validate(dataclasses.replace(cfg, **own))


def params_file_view(cfg: Any) -> dict[str, Any]:
    """``dataclasses.asdict(cfg)`` without the fields whose defaults are the URDF's: what a
    shipped params file holds (its tests compare the two)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if spec_of(f).urdf:
            continue
        out[f.name] = params_file_view(value) if dataclasses.is_dataclass(value) else value
    return out


def check_keys(d: Any, allowed: set[str], where: str) -> dict[str, Any]:
    """``d`` as a mapping whose keys are all ``allowed``; ConfigError names a typo by its path
    (``obstacles[0]: unknown keys ['raduis']``), which would otherwise mean a silent default."""
    if not isinstance(d, dict):
        msg = f'{where}: expected a mapping, got {d!r}'
        raise ConfigError(msg)
    unknown = sorted(str(k) for k in set(d) - allowed)
    if unknown:
        msg = f'{where}: unknown keys {unknown} (known: {sorted(allowed)})'
        raise ConfigError(msg)
    return d
