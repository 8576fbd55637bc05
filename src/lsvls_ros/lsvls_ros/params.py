"""Declaring node parameters with descriptors, ranges and clear failures.

A node lists its parameters as ``ParamSpec`` rows; ``declare_parameters``
declares each with a ``ParameterDescriptor`` (description with units, range,
read-only flag) and returns the validated values. A value out of range, of the
wrong type or not finite raises ``ParameterError`` naming the node and the
parameter; ``lsvls_ros.runner.run_node`` turns it into exit code 2.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node


class ParameterError(ValueError):
    """A node parameter is missing, mistyped or out of range."""


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    ``unit`` goes into the description (``'m/s'``, ``'px'``, ``'-'`` for none);
    ``minimum``/``maximum`` become the descriptor's range for int and float
    values; ``choices`` restricts a string.
    """

    name: str
    default: Any
    description: str
    unit: str = '-'
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None

    def descriptor(self) -> ParameterDescriptor:
        """The rcl_interfaces descriptor for this spec."""
        text = f'{self.description} [{self.unit}]'
        if self.choices:
            text += f' one of: {", ".join(self.choices)}'
        desc = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        if isinstance(self.default, bool):
            desc.type = ParameterType.PARAMETER_BOOL
        elif isinstance(self.default, int):
            desc.type = ParameterType.PARAMETER_INTEGER
            if self.minimum is not None or self.maximum is not None:
                desc.integer_range = [IntegerRange(
                    from_value=int(self.minimum if self.minimum is not None else -2**62),
                    to_value=int(self.maximum if self.maximum is not None else 2**62), step=0)]
        elif isinstance(self.default, float):
            desc.type = ParameterType.PARAMETER_DOUBLE
            if self.minimum is not None or self.maximum is not None:
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(self.minimum if self.minimum is not None else -1e300),
                    to_value=float(self.maximum if self.maximum is not None else 1e300),
                    step=0.0)]
        elif isinstance(self.default, str):
            desc.type = ParameterType.PARAMETER_STRING
        elif isinstance(self.default, (list, tuple)):
            if all(isinstance(v, float) for v in self.default):
                desc.type = ParameterType.PARAMETER_DOUBLE_ARRAY
            elif all(isinstance(v, int) and not isinstance(v, bool) for v in self.default):
                desc.type = ParameterType.PARAMETER_INTEGER_ARRAY
            else:
                desc.type = ParameterType.PARAMETER_STRING_ARRAY
        return desc

    def check(self, value: Any, node_name: str) -> Any:
        """Validate a value (ranges, finiteness, choices); returns it or raises ParameterError."""
        prefix = f'node {node_name!r}: parameter {self.name!r}'
        values = value if isinstance(value, (list, tuple)) else [value]
        for item in values:
            if isinstance(item, float) and not math.isfinite(item):
                raise ParameterError(f'{prefix}: must be finite, got {item!r}')
            if isinstance(item, (int, float)) and not isinstance(item, bool):
                if self.minimum is not None and item < self.minimum:
                    raise ParameterError(f'{prefix}: {item!r} is below the minimum '
                                         f'{self.minimum} {self.unit}')
                if self.maximum is not None and item > self.maximum:
                    raise ParameterError(f'{prefix}: {item!r} is above the maximum '
                                         f'{self.maximum} {self.unit}')
        if self.choices and value not in self.choices:
            raise ParameterError(f'{prefix}: {value!r} is not one of {", ".join(self.choices)}')
        return value


def declare_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node`` and return {name: validated value}."""
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as exc:
            raise ParameterError(f'node {node.get_name()!r}: parameter {spec.name!r}: '
                                 f'{exc}') from exc
        value = param.value
        if isinstance(spec.default, float) and isinstance(value, int):
            value = float(value)
        if isinstance(value, (list, tuple)):
            value = list(value)
        values[spec.name] = spec.check(value, node.get_name())
    return values


def describe_parameters(specs: Sequence[ParamSpec]) -> str:
    """A --help table of parameters: name, default, unit, range, description."""
    rows = []
    for spec in specs:
        rng = ''
        if spec.minimum is not None or spec.maximum is not None:
            rng = f' range [{spec.minimum}, {spec.maximum}]'
        ro = ' (read-only)' if spec.read_only else ''
        rows.append(f'  {spec.name} = {spec.default!r} [{spec.unit}]{rng}{ro}\n'
                    f'      {spec.description}')
    return '\n'.join(rows)
