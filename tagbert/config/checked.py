"""The value rules of the config sections: what a numeric or choice setting must satisfy, and
:class:`Checked`, the base of a section that checks its own values when it is built."""
from __future__ import annotations

import typing

from ..errors import ConfigError, shown


# -- value rules ----------------------------------------------------------------------------------
# What a numeric or choice setting must satisfy, as (test, what the message says). Each section
# checks its own values when it is built (``__post_init__``) and ``RunConfig`` the rules across
# sections, so a config file, a --set override and a dataclass built in code fail the same way.
AT_LEAST_1 = (lambda v: v >= 1, "must be at least 1")
AT_LEAST_0 = (lambda v: v >= 0, "must be at least 0")
POSITIVE = (lambda v: v > 0, "must be greater than 0")
FRACTION = (lambda v: 0 <= v <= 1, "must be in [0, 1]")
FRACTION_BELOW_1 = (lambda v: 0 <= v < 1, "must be in [0, 1)")
ALL_OR_AT_LEAST_1 = (lambda v: v == -1 or v >= 1, "must be -1 (all) or at least 1")


def one_of(*choices: str) -> tuple:
    return (lambda v: v in choices, "must be one of " + ", ".join(repr(c) for c in choices))


class Checked:
    """A config section that checks its values on construction against ``rules``
    (field -> (test, message)); a value no run can use is a ConfigError naming ``section.key``."""

    section: typing.ClassVar[str] = ""
    rules: typing.ClassVar[dict[str, tuple]] = {}

    def __post_init__(self) -> None:
        for key, (ok, rule) in self.rules.items():
            value = getattr(self, key)
            if not ok(value):
                raise ConfigError(f"{self.section}.{key}: {rule}, got {shown(value)}")
