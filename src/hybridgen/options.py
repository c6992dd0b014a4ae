"""Config dataclasses as CLI options: one flag per field, built from the field, read back into it.

``--foo-bar`` is field ``foo_bar``; its type, choices and help come from the dataclass, so an
option is visible where it is consumed. A nested dataclass field (``execution``) contributes its
own fields, plus ``--<name> MODE`` when the class has a ``preset(mode)`` constructor. Unset flags
stay ``None`` in the namespace, so the dataclass default (not a copy of it here) applies.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from typing import Any



def option(default: Any, help: str, **meta: Any) -> Any:  # noqa: A002 - argparse's word
    """A dataclass field with its CLI help (and ``choices``, ``modes``, ``prefix``) in its metadata."""
    return dataclasses.field(default=default, metadata={"help": help, **meta})


def flag(name: str, prefix: str = "") -> str:
    return "--" + (prefix + name).replace("_", "-")


def dest(name: str, prefix: str = "") -> str:
    return (prefix + name).replace("-", "_")


def _base_type(tp: Any) -> Any:
    """``int | None`` -> ``int``; other types unchanged."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0] if len(args) == 1 else str
    return tp


def _parse_bool(text: str) -> bool:
    low = text.lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"{text!r}: expected true or false")


def _optional(tp: Any):  # noqa: ANN202 - an argparse type that also reads "none"
    def parse(text: str):  # noqa: ANN202
        return None if text.lower() == "none" else tp(text)

    parse.__name__ = tp.__name__
    return parse


def add_options(parser: argparse.ArgumentParser | Any, cls: type, *, skip: tuple[str, ...] = (), prefix: str = "",
                modes: tuple[str, ...] = ()) -> None:
    """Add one flag per field of dataclass ``cls`` (recursing into nested dataclass fields)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        tp = _base_type(hints[f.name])
        if dataclasses.is_dataclass(tp):
            sub_modes = tuple(f.metadata.get("modes", ()))
            if sub_modes:
                parser.add_argument(flag(f.name, prefix), dest=dest(f.name, prefix), choices=sub_modes, default=None,
                                   help=f"{f.metadata.get('help', f.name)}: preset {' | '.join(sub_modes)} "
                                        "(each field below overrides it)")
            sub_prefix = prefix + f.metadata.get("prefix", "")
            target = parser.add_argument_group(f"{f.name} ({tp.__name__})", (tp.__doc__ or "").split("\n")[0])
            add_options(target, tp, prefix=sub_prefix)
            continue
        help_text = f.metadata.get("help", f"{cls.__name__}.{f.name}")
        kwargs: dict[str, Any] = {"dest": dest(f.name, prefix), "default": None}
        base, raw = tp, hints[f.name]
        if base is bool:
            kwargs.update(type=_parse_bool, nargs="?", const=True, metavar="BOOL")
        else:
            is_optional = base is not raw
            kwargs["type"] = _optional(base) if is_optional else base
            if "choices" in f.metadata:
                kwargs["choices"] = tuple(f.metadata["choices"])
        if "default" not in help_text:
            help_text = f"{help_text} (default: {_default_of(f)})"
        parser.add_argument(flag(f.name, prefix), help=help_text, **kwargs)


def _default_of(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return "preset" if f.metadata.get("modes") else "defaults"
    return "required"


def build(cls: type, args: argparse.Namespace, *, prefix: str = "", **fixed: Any) -> Any:
    """The dataclass ``cls`` from the flags the user set (plus ``fixed`` values); unset fields keep defaults."""
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name in fixed:
            values[f.name] = fixed[f.name]
            continue
        tp = _base_type(hints[f.name])
        if dataclasses.is_dataclass(tp):
            nested = build_nested(tp, f, args, prefix)
            if nested is not None:
                values[f.name] = nested
            continue
        v = getattr(args, dest(f.name, prefix), None)
        if v is not None:
            values[f.name] = v
    return cls(**values)


def build_nested(tp: type, f: dataclasses.Field, args: argparse.Namespace, prefix: str = "") -> Any:
    """A nested config from its mode flag (a preset) and field flags (overrides on it, or on the class
    defaults); ``None`` when the user set none of them."""
    sub_prefix = prefix + f.metadata.get("prefix", "")
    mode = getattr(args, dest(f.name, prefix), None) if f.metadata.get("modes") else None
    overrides = {g.name: getattr(args, dest(g.name, sub_prefix), None) for g in dataclasses.fields(tp)}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if mode is None and not overrides:
        return None
    base = tp.preset(mode) if mode else tp()
    return dataclasses.replace(base, **overrides)


def routes(parser: argparse.ArgumentParser) -> set[str]:
    """Every ``dest`` the parser fills (for the test that each config field has a CLI route)."""
    return {a.dest for a in parser._actions}  # noqa: SLF001 - argparse has no public list


def require_fields(cls: type, parser: argparse.ArgumentParser, exempt: dict[str, str], prefix: str = "") -> list[str]:
    """Fields of ``cls`` (recursively) with no flag on ``parser`` and no reason in ``exempt``."""
    hints = typing.get_type_hints(cls)
    have, missing = routes(parser), []
    for f in dataclasses.fields(cls):
        tp = _base_type(hints[f.name])
        if dataclasses.is_dataclass(tp):
            missing += require_fields(tp, parser, exempt, prefix + f.metadata.get("prefix", ""))
        elif dest(f.name, prefix) not in have and f"{cls.__name__}.{f.name}" not in exempt:
            missing.append(f"{cls.__name__}.{f.name}")
    return missing
