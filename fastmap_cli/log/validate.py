"""Schema checks of whole logs: the first message that does not match its channel schema.

Readers of logs (the SLAM, the viewer) call :func:`check_messages` before decoding fields,
so a malformed message is one UserError naming the file, topic, time and field, not an
internal error deep inside the numeric code.

jsonschema walks every array item through its validator machinery (about 1 ms for a
181-beam laser scan, most of a loop5 job's reading time), so :func:`problem` first asks a
quick test compiled from the schema (:func:`quick_check`): True only for values the
schema certainly accepts; anything else, and every schema the quick test cannot express,
goes to jsonschema, which finds and words the error exactly as before.
"""

from __future__ import annotations

import functools
import numbers

from fastmap_cli.errors import UserError


@functools.lru_cache(maxsize=None)
def _validator(schema_name: str):
    import jsonschema

    from fastmap_cli.log.schemas import load_schema

    schema = load_schema(schema_name)
    return jsonschema.validators.validator_for(schema)(schema)


def problem(schema_name: str, value) -> str | None:
    """``"field: what is wrong"`` for the most relevant schema error of ``value``, or None."""
    import jsonschema

    quick = quick_check(schema_name)
    if quick is not None and quick(value):
        return None
    errors = list(_validator(schema_name).iter_errors(value))
    if not errors:
        return None
    e = jsonschema.exceptions.best_match(errors)
    where = ".".join(str(p) for p in e.absolute_path) or "(top level)"
    return f"{where}: {' '.join(e.message.split())[:160]}"


@functools.lru_cache(maxsize=None)
def quick_check(schema_name: str):
    """``test(value) -> bool`` for the schema: True only if jsonschema finds no error in
    value (False may still be valid: floats where integers are due, numbers of other
    types). None when the schema uses a keyword the test does not cover."""
    from fastmap_cli.log.schemas import load_schema

    return _compile(load_schema(schema_name), frozenset(type(_validator(schema_name)).VALIDATORS))


def _is_number(v) -> bool:
    return isinstance(v, numbers.Number) and not isinstance(v, bool)


def _plain_number(v) -> bool:
    """An int or float as JSON decodes them (not a bool, not another Number type)."""
    t = type(v)
    return t is int or t is float


# keyword -> what the value must be: jsonschema's type checker, except that "integer" is
# only an int (a float like 2.0 goes to jsonschema) and "number" only an int or float
_TYPE_TESTS = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "number": _plain_number,
    "integer": lambda v: type(v) is int,
    "boolean": lambda v: isinstance(v, bool),
    "null": lambda v: v is None,
}


def _bound(limit, ok):
    """A numeric keyword's test: other values pass (jsonschema ignores them), non-plain numbers fail."""
    def test(v):
        if _plain_number(v):
            return ok(v, limit)
        return not _is_number(v)
    return test


_BOUNDS = {
    "minimum": lambda v, m: v >= m,
    "maximum": lambda v, m: v <= m,
    "exclusiveMinimum": lambda v, m: v > m,
    "exclusiveMaximum": lambda v, m: v < m,
}


def _all_plain_numbers(v: list) -> bool:
    return set(map(type, v)) <= {int, float}


def _compile(schema, asserting: frozenset):
    """The quick test of one (sub)schema, or None. ``asserting``: the validator's keywords
    (any other keyword, as ``title`` or ``description``, is an annotation)."""
    if schema is True:
        return lambda v: True
    if not isinstance(schema, dict):
        return None
    tests = []
    for key, arg in schema.items():
        if key not in asserting:
            continue
        if key == "type":
            names = [arg] if isinstance(arg, str) else list(arg)
            if not names or any(n not in _TYPE_TESTS for n in names):
                return None
            kinds = [_TYPE_TESTS[n] for n in names]
            tests.append(kinds[0] if len(kinds) == 1 else lambda v, kinds=kinds: any(k(v) for k in kinds))
        elif key in _BOUNDS:
            if not _plain_number(arg):
                return None
            tests.append(_bound(arg, _BOUNDS[key]))
        elif key in ("minItems", "maxItems"):
            if type(arg) is not int:
                return None
            if key == "minItems":
                tests.append(lambda v, n=arg: not isinstance(v, list) or len(v) >= n)
            else:
                tests.append(lambda v, n=arg: not isinstance(v, list) or len(v) <= n)
        elif key == "required":
            keys = tuple(arg)
            tests.append(lambda v, keys=keys: not isinstance(v, dict) or all(k in v for k in keys))
        elif key == "properties":
            subs = {k: _compile(sub, asserting) for k, sub in arg.items()}
            if any(t is None for t in subs.values()):
                return None
            tests.append(lambda v, subs=subs: not isinstance(v, dict)
                         or all(k not in v or t(v[k]) for k, t in subs.items()))
        elif key == "additionalProperties":
            if arg is True:
                continue
            if arg is not False:
                return None
            # without patternProperties (not covered): the named properties only
            named = frozenset(schema.get("properties", {}))
            tests.append(lambda v, named=named: not isinstance(v, dict) or named.issuperset(v))
        elif key == "items":
            if arg == {"type": "number"}:
                tests.append(lambda v: not isinstance(v, list) or _all_plain_numbers(v))
                continue
            sub = _compile(arg, asserting)
            if sub is None:
                return None
            tests.append(lambda v, sub=sub: not isinstance(v, list) or all(map(sub, v)))
        else:
            return None
    return lambda v: all(t(v) for t in tests)


def check_messages(reader, source, topics=None, extra=None) -> None:
    """UserError(source, ...) for the first message on ``topics`` (default: every topic with a
    fastmap schema) that does not match its schema; ``extra(topic, msg)`` may add a check
    returning a problem string."""
    from fastmap_cli.log.schemas import schema_for_topic

    present = reader.counts()
    wanted = []
    for t in (present if topics is None else [t for t in topics if t in present]):
        try:
            wanted.append((t, schema_for_topic(t)))
        except KeyError:
            continue
    schema_of = dict(wanted)
    for topic, t_ns, msg in reader.messages(list(schema_of)):
        why = problem(schema_of[topic], msg) or (extra(topic, msg) if extra is not None else None)
        if why is not None:
            raise UserError(source, f"{topic} message at {t_ns} ns: {why}")
