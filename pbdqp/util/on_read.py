"""Dataclass fields computed at their first read: what a call could compute but most callers never
read (a reproduction's imitation metric H, its moments of agreement and final errors) is computed
when it is read, not in every call of a control loop or a map of outcomes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(slots=True, eq=False)
class OnRead:
    """A value computed at its first read: ``function(*arguments)`` (see :class:`ComputedOnRead`).
    (Slots, not frozen: one is made per deferred field of every call, and a frozen dataclass's
    ``__init__`` costs three times a plain one's.)"""

    function: Callable
    arguments: tuple = ()

    def __call__(self):
        return self.function(*self.arguments)


class ComputedOnRead:
    """A dataclass field that takes its value, or an :class:`OnRead` computing it at the field's
    first read (the result is kept in the instance).

    Parameters
    ----------
    default : OnRead, optional
        The field's default, computed at the first read of each instance that was given none
        (``OnRead(list)``: a new empty list per instance, as ``field(default_factory=list)``).
        Without it the field has no default (the dataclass's rule for descriptor fields: the
        class's attribute raises AttributeError).
    """

    def __init__(self, default: OnRead | None = None):
        self.default = default

    def __set_name__(self, owner, name):
        self.key = f"_{name}"

    def __get__(self, obj, owner=None):
        if obj is None:  # the class's attribute: the dataclass reads the field's default here
            if self.default is None:
                raise AttributeError(self.key[1:])
            return self.default
        value = obj.__dict__[self.key]
        if isinstance(value, OnRead):
            value = obj.__dict__[self.key] = value()
        return value

    def __set__(self, obj, value):
        obj.__dict__[self.key] = value
