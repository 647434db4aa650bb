"""What the operators share: the polls (as mixins), object look-ups by name, reports."""
from __future__ import annotations

from typing import Iterable

import bpy

from ...core import BadInput, parse_id_list
from ..export import object_of
from ..lifecycle import LIVE


class IdleJobPoll:
    """Available unless a Find analogy job is running (asked of the live-job registry)."""

    @classmethod
    def poll(cls, context):
        if LIVE.busy:
            cls.poll_message_set("Find analogy is running (Esc or Cancel stops it)")
            return False
        return True


def objects_named(names: str) -> list[bpy.types.Object]:
    """The objects of a comma-separated list of names ('\\,' for a comma in a name)."""
    found = [(n, object_of(n)) for n in parse_id_list(names)]
    missing = [n for n, obj in found if obj is None]
    if missing:
        raise BadInput(f"there is no object named '{missing[0]}'")
    return [obj for _, obj in found]


def report_lines(op: bpy.types.Operator, lines: Iterable[str], level: str = "WARNING") -> None:
    for line in lines:
        op.report({level}, line)
