"""Declaring a node's parameters from its ROS-free table (``lsvls_core.params``).

``declare_parameters`` declares each ``ParamSpec`` with a ``ParameterDescriptor``
(description with units, range, read-only flag) and returns the validated values. A
value out of range, of the wrong type or not finite, or a parameter the table does not
know (given in a params file or with ``-p``), raises ``ParameterError`` naming the node
and the parameter; ``lsvls_ros.runner.run_node`` turns it into exit code 2. A value given
under a former name (``ParamSpec.aliases``) is used with a deprecation warning in the
node's log.
"""

from __future__ import annotations

from typing import Any, Iterable, Sequence
import warnings

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node

from lsvls_core.params import (
    canonical_names,
    DeprecatedParameterWarning,
    ParameterError,
    ParamSpec,
    ROS_BUILTIN_PARAMETERS,
)

__all__ = ['declare_parameters', 'descriptor', 'ParameterError', 'ParamSpec']

_TYPES = {'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
          'float': ParameterType.PARAMETER_DOUBLE, 'str': ParameterType.PARAMETER_STRING,
          'float_list': ParameterType.PARAMETER_DOUBLE_ARRAY,
          'int_list': ParameterType.PARAMETER_INTEGER_ARRAY,
          'str_list': ParameterType.PARAMETER_STRING_ARRAY}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The rcl_interfaces descriptor of a table row."""
    desc = ParameterDescriptor(name=spec.name, description=spec.text(),
                               read_only=spec.read_only, type=_TYPES[spec.kind])
    bounded = spec.minimum is not None or spec.maximum is not None
    if bounded and spec.kind == 'int':
        desc.integer_range = [IntegerRange(
            from_value=int(spec.minimum if spec.minimum is not None else -2**62),
            to_value=int(spec.maximum if spec.maximum is not None else 2**62), step=0)]
    elif bounded and spec.kind == 'float':
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.minimum if spec.minimum is not None else -1e300),
            to_value=float(spec.maximum if spec.maximum is not None else 1e300), step=0.0)]
    return desc


def _given(node: Node) -> dict[str, Any]:
    """The parameter values given to the node (params files, ``-p``, parameter_overrides),
    without rclpy's own (``qos_overrides.*``, ``use_sim_time``, ...).
    """
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy 7.1: name -> Parameter
    return {name: param.value for name, param in overrides.items()
            if not name.startswith('qos_overrides.')}


def declare_parameters(node: Node, specs: Sequence[ParamSpec],
                       ignore: Iterable[str] = ()) -> dict[str, Any]:
    """Declare every spec on ``node`` and return {name: validated value}. ``ignore``: names
    given to the process that belong to other nodes in it (a host and its child nodes see
    each other's ``-p`` values).
    """
    owner = f'node {node.get_name()!r}'
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', DeprecatedParameterWarning)
        given = canonical_names(_given(node), specs, owner,
                                ignore={*ROS_BUILTIN_PARAMETERS, *ignore}, prefer_former=True)
    for warning in caught:
        node.get_logger().warning(str(warning.message))
    values: dict[str, Any] = {}
    for spec in specs:
        # the given value (under its current or former name), as the table's type: an int
        # for a float parameter is accepted, a wrong type is a ParameterError
        default = spec.coerce(given[spec.name], owner) if spec.name in given else spec.default
        if isinstance(default, tuple):
            default = list(default)
        try:
            param = node.declare_parameter(spec.name, default, descriptor(spec),
                                           ignore_override=True)
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as exc:
            raise ParameterError(f'{owner}: parameter {spec.name!r}: {exc}') from exc
        values[spec.name] = spec.check(param.value, owner)
    return values
