"""A config validation error as the one line a user reads: the field's dotted path and
what is allowed there (for an unknown key, the keys its section has)."""

from __future__ import annotations

import typing

from pydantic import BaseModel


def section_type(annotation: object) -> type[BaseModel] | None:
    """The section a field holds (an optional section's too), None for a plain value."""
    for candidate in (annotation, *typing.get_args(annotation)):
        if isinstance(candidate, type) and issubclass(candidate, BaseModel):
            return candidate
    return None


def describe_error(error: dict, model: type[BaseModel]) -> str:
    """One pydantic error of `model` as "path: message"."""
    path = ".".join(str(p) for p in error["loc"])
    if error["type"] == "extra_forbidden":
        owner: type[BaseModel] | None = model
        for part in error["loc"][:-1]:
            field = owner.model_fields.get(str(part)) if owner else None
            owner = section_type(field.annotation) if field else None
        allowed = ", ".join(owner.model_fields) if owner else "see the presets"
        return f"unknown key {path!r}; allowed here: {allowed}"
    message = error["msg"].removeprefix("Value error, ")
    return f"{path}: {message}" if path else message
