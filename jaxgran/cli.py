"""Command-line reading shared by `python -m jaxgran` and the scripts in `experiments/` and `benchmarks/`:
`--set FIELD=VALUE`, a change of one `Scene` field.

VALUE is read as the field's declared type (`Scene`'s annotations, not the type of its current value): an
int, a float, a string, a tuple written comma-separated (`frequencies=7,10`, `input_disks=1,2,4`), and
`none` for None where the field is Optional (`dt=none`, `candidate_shells=none`).
"""

from __future__ import annotations

import dataclasses
import typing

from jaxgran.scene import Scene

_TUPLE_ITEMS = {"frequencies": float, "input_disks": int, "source_disks": int, "tone_amplitudes": float}
_WHAT = {int: ("an integer", "integers"), float: ("a number", "numbers"), str: ("a string", "strings")}


def _declared(name: str) -> tuple[type, bool]:
    """`(type, optional)` of Scene field `name`: `Optional[int]` is `(int, True)`."""
    kind = typing.get_type_hints(Scene)[name]
    args = typing.get_args(kind)
    if type(None) in args:
        return next(a for a in args if a is not type(None)), True
    return kind, False


def _assignment(assignment: str) -> tuple[str, object]:
    """`(name, value)` from `FIELD=VALUE`, VALUE read as the field's declared type."""
    if "=" not in assignment:
        raise ValueError(f"--set expects FIELD=VALUE, got {assignment!r}")
    name, text = assignment.split("=", 1)
    known = sorted(f.name for f in dataclasses.fields(Scene))
    if name not in known:
        raise ValueError(f"--set: unknown Scene field {name!r}; known fields: {known}")
    kind, optional = _declared(name)
    what = f"{_WHAT[_TUPLE_ITEMS[name]][1]}, comma-separated" if kind is tuple else _WHAT[kind][0]
    if text.lower() == "none":
        if not optional:
            raise ValueError(f"--set {name}: {name} cannot be none, it takes {what}")
        return name, None
    try:
        if kind is tuple:
            return name, tuple(_TUPLE_ITEMS[name](v) for v in text.split(",") if v)
        return name, kind(text)
    except ValueError:
        raise ValueError(f"--set {name}: cannot read {text!r} as {what}") from None


def parse_assignments(scene: Scene, assignments) -> dict:
    """The Scene changes of command-line `FIELD=VALUE` strings, checked on `scene`: a value it refuses
    (`Scene`'s validation, one line naming the field and its range) is refused here, before any work."""
    changes = dict(_assignment(a) for a in assignments)
    scene.replace(**changes)
    return changes
