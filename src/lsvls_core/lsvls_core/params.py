"""Node parameter tables, ROS-free: one row per setting, the single source of its default.

Each package lists its nodes' parameters as ``ParamSpec`` rows in its own ``params``
module (``triangulation.params``, ``ekf_tracker.params``, ...). From that table

* the node declares its parameters with descriptors and ranges
  (``lsvls_ros.params.declare_parameters``),
* the offline replay, the simulated pipelines and the scenario suite resolve the same
  ``params/*.yaml`` files with ``resolve`` / ``load_node_parameters`` and build the cores'
  configurations with the same functions the node uses,
* ``params/<node>.yaml`` is rendered (``render_yaml``) and a test checks that the shipped
  file is what the table renders.

A renamed parameter keeps its old name as an alias (``ParamSpec.aliases``): a value given
under the old name is used, with a ``DeprecatedParameterWarning`` naming the new one (the
ROS convention for renamed parameters). An unknown name is a ``ParameterError``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from pathlib import Path
import textwrap
from typing import Any, Iterable, Mapping, Sequence
import warnings

from lsvls_core.config import ConfigError, load_yaml_mapping


class ParameterError(ValueError):
    """A node parameter is unknown, missing, mistyped or out of range."""


class DeprecatedParameterWarning(FutureWarning):
    """A parameter was given under its former name (shown by default: it is for users)."""


#: Parameters every rclpy node has (declared by rclpy itself).
ROS_BUILTIN_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    ``unit`` goes into the description (``'m/s'``, ``'px'``, ``'-'`` for none);
    ``minimum``/``maximum`` bound int and float values (and every item of a list);
    ``choices`` restricts a string; ``aliases`` are former names, still accepted with a
    deprecation warning. The type of ``default`` is the parameter's type (an int given
    for a float parameter is accepted).
    """

    name: str
    default: Any
    description: str
    unit: str = '-'
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    aliases: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        """'bool', 'int', 'float', 'str', 'float_list', 'int_list' or 'str_list'."""
        d = self.default
        if isinstance(d, bool):
            return 'bool'
        if isinstance(d, int):
            return 'int'
        if isinstance(d, float):
            return 'float'
        if isinstance(d, str):
            return 'str'
        if all(isinstance(v, float) for v in d):
            return 'float_list'
        if all(isinstance(v, int) and not isinstance(v, bool) for v in d):
            return 'int_list'
        return 'str_list'

    def text(self) -> str:
        """The description with unit, choices and range, as the descriptor and YAML show it."""
        text = f'{self.description} [{self.unit}]'
        if self.choices:
            text += f' one of: {", ".join(self.choices)}'
        if self.minimum is not None or self.maximum is not None:
            text += f', range [{_fmt(self.minimum)}, {_fmt(self.maximum)}]'
        if self.read_only:
            text += ' (read-only)'
        return text

    def coerce(self, value: Any, owner: str) -> Any:
        """``value`` as this parameter's type (int -> float, tuple -> list), or raise."""
        prefix = f'{owner}: parameter {self.name!r}'
        kind = self.kind
        if kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind.endswith('_list'):
            if not isinstance(value, (list, tuple)):
                raise ParameterError(f'{prefix}: must be a list, got {value!r}')
            value = list(value)
            if kind == 'float_list':
                value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                         for v in value]
            item = {'float_list': float, 'int_list': int, 'str_list': str}[kind]
            if not all(isinstance(v, item) and not isinstance(v, bool) for v in value):
                raise ParameterError(f'{prefix}: every item must be a {item.__name__}, '
                                     f'got {value!r}')
            return value
        expected = {'bool': bool, 'int': int, 'float': float, 'str': str}[kind]
        if not isinstance(value, expected) or (kind != 'bool' and isinstance(value, bool)):
            raise ParameterError(f'{prefix}: must be a {expected.__name__}, got {value!r}')
        return value

    def check(self, value: Any, owner: str) -> Any:
        """Validate a value (type, ranges, finiteness, choices); returns it or raises."""
        value = self.coerce(value, owner)
        prefix = f'{owner}: parameter {self.name!r}'
        values = value if isinstance(value, list) else [value]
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


#: The ``rig_file`` parameter every node that needs the rig has.
RIG_FILE = ParamSpec('rig_file', '', "rig file (params/rig.yaml format: cameras, route, marker "
                     "layout); '' = the default params/rig.yaml", read_only=True)


def defaults(specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """{name: default} of a table (lists copied)."""
    return {s.name: list(s.default) if isinstance(s.default, (list, tuple)) else s.default
            for s in specs}


def alias_map(specs: Sequence[ParamSpec]) -> dict[str, str]:
    """{old name: current name} of a table."""
    return {old: s.name for s in specs for old in s.aliases}


def canonical_names(given: Mapping[str, Any], specs: Sequence[ParamSpec], owner: str, *,
                    ignore: Iterable[str] = ROS_BUILTIN_PARAMETERS,
                    prefer_former: bool = False) -> dict[str, Any]:
    """``given`` with former names replaced by current ones.

    A former name warns (``DeprecatedParameterWarning`` naming the new one); a name the
    table does not know raises ``ParameterError``; names in ``ignore`` are dropped. A value
    given under both names is an error, or with ``prefer_former`` (a node, whose overrides
    merge the shipped file, which uses the current names, with the user's) the former
    name's value is used, with a warning.
    """
    known = {s.name for s in specs}
    old = alias_map(specs)
    ignore = set(ignore)
    out: dict[str, Any] = {}
    for name, value in given.items():
        if name in ignore:
            continue
        if name in old:
            new = old[name]
            if new in given and not prefer_former:
                raise ParameterError(f'{owner}: parameter {name!r} is the former name of '
                                     f'{new!r}; give only {new!r}')
            warnings.warn(f'{owner}: parameter {name!r} is deprecated, use {new!r}',
                          DeprecatedParameterWarning, stacklevel=3)
            out[new] = value
        elif name in known:
            if not (prefer_former and any(o in given for o, n in old.items() if n == name)):
                out[name] = value
        else:
            close = sorted(n for n in known if n.split('_')[0] == name.split('_')[0])
            hint = f' (similar: {", ".join(close)})' if close else ''
            raise ParameterError(f'{owner}: unknown parameter {name!r}{hint}')
    return out


def resolve(specs: Sequence[ParamSpec], given: Mapping[str, Any], owner: str
            ) -> dict[str, Any]:
    """Every parameter of the table: the given values (checked), defaults for the rest, and
    the given values of rclpy's own parameters (``ROS_BUILTIN_PARAMETERS``).
    """
    values = defaults(specs)
    by_name = {s.name: s for s in specs}
    for name, value in canonical_names(given, specs, owner).items():
        values[name] = by_name[name].check(value, owner)
    # rclpy's own parameters (use_sim_time, ...) pass through unchecked
    values.update({k: v for k, v in given.items() if k in ROS_BUILTIN_PARAMETERS})
    return values


def section_keys(name: str, namespace: str = '') -> set[str]:
    """Keys of a ros__parameters file whose section applies to node ``name`` in ``namespace``
    (its name, full name, ``/**`` or ``/**/<name>``), as rcl reads them.
    """
    fqn = f'{namespace.rstrip("/")}/{name}' if namespace else f'/{name}'
    return {name, '/' + name, fqn, fqn.lstrip('/'), '/**', '/**/' + name}


def read_sections(files: Iterable[str | Path], keys: set[str]) -> dict[str, Any]:
    """The ``ros__parameters`` of the sections keyed by one of ``keys``, merged over the
    files in order (later files override earlier ones).

    Raises ConfigError naming the file for unreadable or malformed files.
    """
    merged: dict[str, Any] = {}
    for path in files:
        data = load_yaml_mapping(path)
        for key, section in data.items():
            if key not in keys:
                continue
            if not isinstance(section, dict) or not isinstance(
                    section.get('ros__parameters', {}), dict):
                raise ConfigError(f'{path}: section {key!r} must hold a ros__parameters '
                                  f'mapping')
            merged.update(section.get('ros__parameters', {}))
    return merged


def load_node_parameters(specs: Sequence[ParamSpec], files: Iterable[str | Path], name: str,
                         namespace: str = '', overrides: Mapping[str, Any] | None = None
                         ) -> dict[str, Any]:
    """The values node ``name`` runs with given these params files and ``overrides``
    (``-p`` style, applied last): the loader shared by the live graph's bring-up, the
    offline replay and the simulations. Former names are mapped file by file, so a later
    file's old name overrides an earlier file's new one.
    """
    owner = f'node {name!r}' if not namespace else f'node {namespace.rstrip("/")}/{name}'
    keys = section_keys(name, namespace)
    given: dict[str, Any] = {}
    sources = [read_sections([path], keys) for path in files] + [dict(overrides or {})]
    for source in sources:
        builtins = {k: v for k, v in source.items() if k in ROS_BUILTIN_PARAMETERS}
        given.update(canonical_names(source, specs, owner))
        given.update(builtins)
    return resolve(specs, given, owner)


def default_of(specs: Sequence[ParamSpec], name: str) -> Any:
    """The default of parameter ``name`` of a table (for a config dataclass's field)."""
    for spec in specs:
        if spec.name == name:
            return tuple(spec.default) if isinstance(spec.default, list) else spec.default
    raise KeyError(f'no parameter {name!r} in the table')


def config_from_values(cls: type, values: Mapping[str, Any], **extra: Any) -> Any:
    """An instance of the config dataclass ``cls`` from resolved parameter values: each field
    whose name is a parameter takes its value (lists as tuples), ``extra`` the rest.
    Raises ValueError (the dataclass's own checks) on a bad combination.
    """
    kwargs: dict[str, Any] = {}
    for f in fields(cls):
        if f.name in extra:
            kwargs[f.name] = extra[f.name]
        elif f.name in values:
            value = values[f.name]
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


def _float_text(value: float) -> str:
    """The shortest text that reads back as exactly ``value`` in YAML 1.1 (PyYAML) and in
    rcl's parser: a dot in the mantissa and a signed exponent (``2.5e-05``, ``1.0e+06``).
    """
    if math.isnan(value):
        return '.nan'
    if math.isinf(value):
        return '.inf' if value > 0 else '-.inf'
    text = repr(value)
    if 'e' in text:
        mant, exp = text.split('e')
        if '.' not in mant:
            mant += '.0'
        if exp[0] not in '+-':
            exp = '+' + exp
        return f'{mant}e{exp}'
    return text if '.' in text else text + '.0'


def _fmt(value: Any) -> str:
    """A value in YAML flow syntax (floats exact: they read back as the same double)."""
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _float_text(value)
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return '[' + ', '.join(_fmt(v) for v in value) + ']'


def render_yaml(section: str, header: str, specs: Sequence[ParamSpec],
                values: Mapping[str, Any] | None = None) -> str:
    """A ``ros__parameters`` file: ``header`` (comment lines), then every parameter of the
    table with its description as a comment and its value (``values``, else the default).
    """
    values = {**defaults(specs), **(values or {})}
    lines = [line.rstrip() for line in header.strip('\n').splitlines()]
    lines += ['', f'{section}:', '  ros__parameters:']
    for spec in specs:
        lines += ['    # ' + line for line in textwrap.wrap(spec.text(), 90)]
        lines.append(f'    {spec.name}: {_fmt(values[spec.name])}')
    return '\n'.join(lines) + '\n'


def describe_parameters(specs: Sequence[ParamSpec]) -> str:
    """A --help table of parameters: name, default, unit, range, description."""
    rows = []
    for spec in specs:
        rng = ''
        if spec.minimum is not None or spec.maximum is not None:
            rng = f' range [{spec.minimum}, {spec.maximum}]'
        ro = ' (read-only)' if spec.read_only else ''
        old = f' (formerly {", ".join(spec.aliases)})' if spec.aliases else ''
        rows.append(f'  {spec.name} = {spec.default!r} [{spec.unit}]{rng}{ro}{old}\n'
                    f'      {spec.description}')
    return '\n'.join(rows)
