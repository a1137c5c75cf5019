"""
Declaring a table of :class:`~.param_schema.ParamSpec` on a node, and reading it back.

Every parameter is declared with a value, never typed-but-unset: rclpy answers a
``get_parameters`` request that names an unset parameter with an empty list for the whole
request, so ``ros2 param dump`` and rqt would lose every parameter. Empty arrays cannot be
passed either (rcl reads ``[]`` from a params file or ``-p`` as "not set"), so a parameter
whose default depends on the robot (``derived``: joint names, URDF velocity limits) is
declared with the value the node computes from the model: a dump then shows what is in
force, and loading it back gives the same node.
"""

from __future__ import annotations

import array
from typing import Any, Callable, Iterable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from singular_filter.core.errors import ConfigError
from singular_filter.ros import param_schema as schema
from singular_filter.ros.param_schema import ParamSpec


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    """
    Build the ParameterDescriptor of a spec.

    Doubles (and double arrays) are dynamically typed so that an integer, as
    ``ros2 param set node p 1`` or ``-p p:=1`` sends it, is accepted; a pre-set callback
    (:func:`coerce_integers`) turns it into a double before rclpy checks the
    FloatingPointRange, and the node's on-set callback rejects anything that is not a number.
    """
    text = spec.description
    if spec.choices:
        text += ' Choices: ' + ', '.join(spec.choices) + '.'
    d = ParameterDescriptor(description=text, read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.kind in (schema.DOUBLE, schema.DOUBLE_ARRAY):
        d.dynamic_typing = True
    if spec.bounds is not None and spec.kind == schema.DOUBLE:
        d.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.bounds.low),
                to_value=float(spec.bounds.high),
                step=float(spec.bounds.step),
            )
        ]
    elif spec.bounds is not None and spec.kind == schema.INTEGER:
        d.integer_range = [
            IntegerRange(
                from_value=int(spec.bounds.low),
                to_value=int(spec.bounds.high),
                step=int(spec.bounds.step),
            )
        ]
    return d


def plain(value: Any) -> Any:
    """Return a parameter value as plain Python (rclpy returns arrays as array.array)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


def declare(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """
    Declare every spec that is not ``derived`` with its default; return name -> value.

    A value given by the user (``-p``, ``--params-file``) replaces the default, as usual.
    """
    values = {}
    for spec in specs:
        if spec.derived:
            continue
        default = schema.coerce(spec, spec.default)
        p = node.declare_parameter(spec.name, default, descriptor_for(spec))
        values[spec.name] = schema.coerce(spec, plain(p.value))
    return values


def declare_checked(
    node: Node, specs: Iterable[ParamSpec], validate: Callable[[dict], list[str]]
) -> dict[str, Any]:
    """
    Declare a node's table, check the whole set, and return it in the promised types.

    The ``derived`` specs are not declared yet (the caller declares them once the model is
    loaded, :func:`declare_derived`); their value here is the user's, or ``[]``. Raises
    ConfigError with every reason ``validate(values)`` gives.
    """
    specs = tuple(specs)
    values = declare(node, specs)
    values.update({spec.name: given(node, spec) or [] for spec in specs if spec.derived})
    reasons = validate(values)
    if reasons:
        raise ConfigError('; '.join(reasons))
    table = schema.by_name(specs)
    return {k: schema.coerce(table[k], x) for k, x in values.items()}


def given(node: Node, spec: ParamSpec) -> Any | None:
    """
    Return the value the user gave for a ``derived`` spec, or None; declares nothing.

    The parameter is declared dynamically typed and unset to read the override through
    rclpy's public API, then undeclared again, so :func:`declare_derived` can declare it
    with its value. The value is returned as given; the caller validates it.
    """
    p = node.declare_parameter(spec.name, None, ParameterDescriptor(dynamic_typing=True))
    value = None if p.type_ == Parameter.Type.NOT_SET else plain(p.value)
    node.undeclare_parameter(spec.name)
    return value


def declare_derived(node: Node, spec: ParamSpec, value: Any) -> Any:
    """Declare a ``derived`` spec with ``value`` (a user's override still wins); return it."""
    p = node.declare_parameter(spec.name, schema.coerce(spec, value), descriptor_for(spec))
    return schema.coerce(spec, plain(p.value))


def coerce_integers(table: Mapping[str, ParamSpec]) -> Callable[[list], list]:
    """
    Build a pre-set parameters callback: integers sent to double parameters become doubles.

    ``ros2 param set node p 1`` sends an INTEGER; without this, rclpy would check it against
    the FloatingPointRange as an integer and a user would have to type ``1.0``.
    """

    def callback(parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for p in parameters:
            spec = table.get(p.name)
            if spec is not None and spec.kind == schema.DOUBLE:
                if p.type_ == Parameter.Type.INTEGER:
                    p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif spec is not None and spec.kind == schema.DOUBLE_ARRAY:
                if p.type_ == Parameter.Type.INTEGER_ARRAY:
                    p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in p.value])
            out.append(p)
        return out

    return callback
