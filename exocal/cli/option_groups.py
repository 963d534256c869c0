"""Options several commands share, declared once: a dataclass whose fields are typer options.

A command parameter annotated with such a dataclass (``motion: MotionOptions = MotionOptions()``)
stands for all of its fields. :func:`expand_option_groups` puts the fields into the command's
signature in that parameter's place, so typer shows them as the command's own options (same flags,
help, defaults and panels, in field order), and calls the command with one instance built from the
parsed values. The field names are the command's parameter names (what :func:`exocal.cli.ui.error_boundary`
maps core messages' parameters to flags by).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


def _group_fields(cls: type[Any]) -> list[inspect.Parameter]:
    """One keyword parameter per field of the dataclass ``cls`` (its typer annotation and default)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    params = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default: Any = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = inspect.Parameter.empty
        kind = inspect.Parameter.KEYWORD_ONLY
        params.append(inspect.Parameter(f.name, kind, default=default, annotation=hints[f.name]))
    return params


def expand_option_groups(fn: F) -> F:
    """``fn`` with each dataclass-annotated parameter replaced by the dataclass's fields (see the module)."""
    sig = inspect.signature(fn, eval_str=True)
    params: list[inspect.Parameter] = []
    groups: dict[str, tuple[type[Any], list[str]]] = {}
    for p in sig.parameters.values():
        cls = p.annotation
        if isinstance(cls, type) and dataclasses.is_dataclass(cls):
            fields = _group_fields(cls)
            groups[p.name] = (cls, [f.name for f in fields])
            params.extend(fields)
        else:
            params.append(p.replace(kind=inspect.Parameter.KEYWORD_ONLY))
    names = [p.name for p in params]
    clashes = sorted({n for n in names if names.count(n) > 1})
    if clashes:
        raise TypeError(f"{fn.__name__}: option group fields clash with other parameters: {', '.join(clashes)}")

    @functools.wraps(fn)
    def wrapper(**kwargs: Any) -> Any:
        for name, (cls, fields) in groups.items():
            kwargs[name] = cls(**{f: kwargs.pop(f) for f in fields})
        return fn(**kwargs)

    new_sig = sig.replace(parameters=params)
    wrapper.__signature__ = new_sig  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in params} | {"return": new_sig.return_annotation}
    return wrapper  # type: ignore[return-value]
