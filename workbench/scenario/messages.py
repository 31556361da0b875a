"""How a scenario that does not fit is reported: one :class:`ConfigError` line.

A pydantic error becomes ``key.path: message`` (:func:`format_error`): the path as the user wrote
it (no union tags), an unknown key with the closest valid one (``did you mean …?``), an unknown or
missing component type with the names that are known. Keys are written plainly, or quoted when
they are not printable text (:func:`dotted`), so that an error stays one line whatever the file
holds.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Any, Literal

from workbench.errors import WorkbenchError
from workbench.scenario.sections import component_registry


class ConfigError(WorkbenchError):
    """A scenario file (or an override) that does not fit the schema."""


def dotted(parts, sep: str = ".") -> str:
    """Key names joined for a message; a name that is not plain printable text is quoted, so
    that an error stays one line whatever the file's keys hold."""
    return sep.join(p if p.isprintable() and p.strip() == p and p else repr(p)
                    for p in map(str, parts))


def format_error(err: Mapping[str, Any], data: dict, model) -> str:
    """One pydantic error → ``key.path: message``, without union tags in the path."""
    path, node = [], data
    for part in err["loc"]:
        if isinstance(node, dict) and part in node:
            path.append(str(part))
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            path.append(str(part))
            node = node[part]
        elif err["type"] == "missing" and part == err["loc"][-1]:
            path.append(str(part))
    where = dotted(path) or "(top level)"
    registry = component_registry(path)
    tag_error = err["type"] == "union_tag_invalid" or (
        err["type"] == "literal_error" and path and path[-1] == "type")
    if registry is not None and tag_error:
        named = path[0] in ("sensors", "estimators")
        section = _get(data, path[:2] if named else path[:1])
        name = section.get("type") if isinstance(section, dict) else None
        known = ", ".join(registry.names()) or "none registered yet"
        key = dotted(path[:2] if named else path[:1])
        return f"{key}.type: unknown {registry.kind} {name!r} (known: {known})"
    if err["type"] == "extra_forbidden":
        guess = _closest_key(model, data, path)
        hint = f" (did you mean {guess!r}?)" if guess else ""
        return f"{where}: unknown key{hint}"
    if err["type"] == "union_tag_not_found":  # a component or vehicle section without its tag
        tag = str(err.get("ctx", {}).get("discriminator", "type")).strip("'\"")
        choices = _tag_values(model, data, path)
        known = f" (one of: {', '.join(choices)})" if choices else ""
        return f"{where}.{tag}: required{known}"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if err["type"] not in ("missing", "model_type", "union_tag_invalid") and \
            not isinstance(err.get("input"), dict):
        msg = f"{msg} (got {err.get('input')!r})"
    return f"{where}: {msg}"


def _closest_key(model, data, path) -> str | None:
    """The valid key closest to the unknown ``path[-1]``: a sibling, else one a level down
    (``design.rate_crossover_hz`` for ``rate_crosover_hz`` in a controller section)."""
    known = _known_keys(model, data, path[:-1])
    candidates = {k: k for k in known}
    for key in known:
        for sub in _known_keys(model, data, path[:-1] + [key]):
            candidates.setdefault(sub, f"{key}.{sub}")  # a sibling of the same name wins
    scored = [(difflib.SequenceMatcher(None, path[-1], leaf).ratio(), leaf in known, leaf)
              for leaf in candidates]
    best = max(scored, default=None)
    return candidates[best[2]] if best and best[0] >= 0.6 else None


def _tag_values(model, data, path) -> list[str]:
    """The tag values a union section at ``path`` accepts (sensor types, vehicle profiles …)."""
    registry = component_registry(path)
    if registry is not None:
        return list(registry.names())
    ann = model
    for part in path:
        members = [a for a in _flatten_union(ann) if hasattr(a, "model_fields")]
        field = members[0].model_fields.get(part) if members else None
        if field is None:
            return []
        ann = field.annotation
    values = []
    for member in _flatten_union(ann):
        for f in getattr(member, "model_fields", {}).values():
            if getattr(f.annotation, "__origin__", None) is Literal and len(f.annotation.__args__) == 1:
                values += [str(v) for v in f.annotation.__args__]
                break
    return values


def _known_keys(ann, data, path) -> list[str]:
    """Field names valid at ``path`` below a value of type ``ann`` holding ``data``."""
    given = data if isinstance(data, dict) else {}
    model = _pick_member(ann, given)
    if not path:
        return list(model.model_fields) if model is not None else []
    below = given.get(path[0], {})
    if model is not None:
        field = model.model_fields.get(path[0])
        return _known_keys(field.annotation, below, path[1:]) if field else []
    maps = [a for a in _flatten_union(ann) if getattr(a, "__origin__", None) is dict]
    return _known_keys(maps[0].__args__[1], below, path[1:]) if maps else []


def _pick_member(ann, given: dict):
    """The model in ``ann`` (a model or a union) the user meant: its tag (a Literal field)
    matches, else it shares the most keys with the data."""
    members = [a for a in _flatten_union(ann) if hasattr(a, "model_fields")]
    if not members:
        return None

    def score(m):
        tag = sum(given.get(k) in getattr(f.annotation, "__args__", ())
                  for k, f in m.model_fields.items()
                  if getattr(f.annotation, "__origin__", None) is Literal and k in given)
        return 1000 * tag + len(set(given) & set(m.model_fields))

    return max(members, key=score)


def _flatten_union(ann):
    """The alternatives of a Union / Optional / Annotated type (anything else: itself)."""
    import types
    import typing

    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _flatten_union(typing.get_args(ann)[0])
    if origin is typing.Union or origin is types.UnionType:
        return [m for a in typing.get_args(ann) for m in _flatten_union(a)]
    return [ann]


def _get(data, path):
    for part in path:
        data = data.get(part, {}) if isinstance(data, dict) else {}
    return data
