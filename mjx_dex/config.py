"""Typed dataclass configs: validation with field names, command-line overrides, dicts.

Every config is a frozen dataclass whose ``__post_init__`` calls ``check``; nested
configs are fields holding other dataclasses. ``apply_overrides(config,
{"agent.learning_rate": "1e-3"})`` returns a new config with converted, validated values.
"""

import ast
import dataclasses
import difflib
import inspect
import textwrap
import types
import typing
from typing import Any, Iterable, Mapping


class ConfigError(ValueError):
    """An invalid configuration value; the message names the field."""


def check(condition: bool, field: str, message: str) -> None:
    if not condition:
        raise ConfigError(f"invalid config value for {field!r}: {message}")


def _convert(text: str, annotation: Any, field: str) -> Any:
    """Converts a command-line string to the field's annotated type."""
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        choices = typing.get_args(annotation)
        check(text in choices, field, f"{text!r} is not one of {list(choices)}")
        return text
    if origin in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if text.lower() in ("none", "null") and len(members) < len(typing.get_args(annotation)):
            return None
        return _convert(text, members[0], field)
    if origin is tuple:
        member_types = typing.get_args(annotation)
        parts = [p.strip() for p in text.strip("()[] ").split(",") if p.strip()]
        if len(member_types) == 2 and member_types[1] is Ellipsis:
            return tuple(_convert(p, member_types[0], field) for p in parts)
        check(len(parts) == len(member_types), field, f"expected {len(member_types)} comma-separated values, got {text!r}")
        return tuple(_convert(p, t, field) for p, t in zip(parts, member_types))
    if annotation is bool:
        lowered = text.lower()
        check(lowered in ("true", "false", "1", "0", "yes", "no"), field, f"expected true or false, got {text!r}")
        return lowered in ("true", "1", "yes")
    if annotation in (int, float, str):
        try:
            return annotation(text)
        except ValueError:
            raise ConfigError(f"invalid config value for {field!r}: expected {annotation.__name__}, got {text!r}") from None
    raise ConfigError(f"field {field!r} of type {annotation} cannot be set from the command line")


def field_names(config: Any, prefix: str = "") -> list[str]:
    """All settable dotted field names of a (nested) config."""
    names = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            names += field_names(value, f"{prefix}{f.name}.")
        else:
            names.append(prefix + f.name)
    return names


def field_docstrings(config_type: type) -> dict[str, str]:
    """The string literal under each field of a dataclass (and of its bases), by field name."""
    docs: dict[str, str] = {}
    for klass in reversed(config_type.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body
        for node, following in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(following, ast.Expr) \
                    and isinstance(following.value, ast.Constant) and isinstance(following.value.value, str):  # fmt: skip
                docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def describe_fields(config: Any, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """(dotted name, type, current value, docstring) of every settable field of a (nested) config."""
    rows = []
    hints = typing.get_type_hints(type(config))
    docs = field_docstrings(type(config))
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            rows += describe_fields(value, f"{prefix}{f.name}.")
        else:
            annotation = hints.get(f.name, f.type)
            type_name = annotation.__name__ if isinstance(annotation, type) else str(annotation).replace("typing.", "")
            rows.append((prefix + f.name, type_name, repr(value), docs.get(f.name, "")))
    return rows


def apply_overrides(config: Any, overrides: Mapping[str, str]) -> Any:
    """A copy of ``config`` with dotted-name string overrides applied and validated."""
    nested: dict[str, dict[str, str]] = {}
    direct: dict[str, Any] = {}
    hints = typing.get_type_hints(type(config))
    known = {f.name: f for f in dataclasses.fields(config)}
    for name, text in overrides.items():
        head, _, rest = name.partition(".")
        if head not in known:
            names = field_names(config)
            close = difflib.get_close_matches(name, names, n=1) or difflib.get_close_matches(head, list(known), n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise ConfigError(f"unknown config field {name!r}; {hint}known fields: {', '.join(names)}")
        value = getattr(config, head)
        if rest:
            if not dataclasses.is_dataclass(value):
                raise ConfigError(f"config field {head!r} has no sub-field {rest!r}")
            nested.setdefault(head, {})[rest] = text
        elif dataclasses.is_dataclass(value):
            raise ConfigError(f"config field {name!r} is a section; set its fields, e.g. {name}.{dataclasses.fields(value)[0].name}")
        else:
            direct[head] = _convert(text, hints[head], name)
    for head, sub_overrides in nested.items():
        try:
            direct[head] = apply_overrides(getattr(config, head), sub_overrides)
        except ConfigError as error:
            message = str(error).replace("'", f"'{head}.", 1).replace("did you mean '", f"did you mean '{head}.")
            raise ConfigError(message) from None
    return dataclasses.replace(config, **direct)


def parse_cli_overrides(arguments: Iterable[str]) -> dict[str, str]:
    """``["--agent.learning_rate", "1e-3", "--seed=2"]`` -> ``{"agent.learning_rate": "1e-3", "seed": "2"}``;
    hyphens in names read as underscores (``--num-episodes`` is ``--num_episodes``)."""
    arguments = list(arguments)
    overrides, index = {}, 0
    while index < len(arguments):
        argument = arguments[index]
        if not argument.startswith("--"):
            raise ConfigError(f"expected --section.field value, got {argument!r}")
        name = argument[2:]
        if "=" in name:
            name, value = name.split("=", 1)
        else:
            if index + 1 >= len(arguments):
                raise ConfigError(f"missing value for --{name}")
            index += 1
            value = arguments[index]
        overrides[name.replace("-", "_")] = value
        index += 1
    return overrides


def to_dict(config: Any) -> dict[str, Any]:
    return dataclasses.asdict(config)


def from_dict(config_type: type, values: Mapping[str, Any]) -> Any:
    """``to_dict``'s inverse: the dataclass ``config_type`` from a dict of its fields (as read
    from JSON: nested sections are dicts, tuples are lists); validated by its ``__post_init__``."""
    hints = typing.get_type_hints(config_type)
    known = {f.name for f in dataclasses.fields(config_type) if f.init}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"{config_type.__name__} has no field(s) {unknown}; its fields: {', '.join(sorted(known))}")

    def convert(value, annotation):
        if dataclasses.is_dataclass(annotation) and isinstance(value, Mapping):
            return from_dict(annotation, value)
        if isinstance(value, list):
            return tuple(convert(v, None) for v in value)
        return value

    return config_type(**{name: convert(value, hints.get(name)) for name, value in values.items()})
