"""What is derived from an object kept beside it, not in it: one table for every cache.

The controller derives much from a learned skill, a robot and their targets once and reuses it on
every call (the targets of eq. 12, the moments the demonstrations agree on, the robot's limit rows,
the compiled kernel's arrays, …). Those are kept here, in a table keyed by the object itself (by
identity, weakly: an entry goes when its object does), never written into the object's own
attributes: a user's Skill or Robot carries nothing it was not made with, a copy of it starts with
nothing derived, and this module is the one place that says where derived data lives.
"""

from __future__ import annotations

import weakref

_DERIVED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def derived_of(owner) -> dict:
    """The dict of what has been derived from ``owner`` (an object compared by identity), made empty
    at its first use and freed with ``owner``."""
    try:
        return _DERIVED[owner]
    except KeyError:
        return _DERIVED.setdefault(owner, {})
