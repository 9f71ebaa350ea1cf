"""Errors and warnings of bag writing, reading and loading."""

from __future__ import annotations

from .damage import Damage


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says which file and why."""


class MissingTopicError(BagError):
    """A topic the caller needs is not in the bag.

    Attributes:
        topic: the missing topic.
        available: the topics the bag does have.
    """

    def __init__(self, topic: str, available: list[str], bag: str = "") -> None:
        self.topic = topic
        self.available = sorted(available)
        where = f" {bag}" if bag else ""
        listing = ", ".join(self.available) if self.available else "none"
        super().__init__(f"bag{where} has no topic {topic!r} (it has: {listing})")


class TruncatedBagWarning(UserWarning):
    """A bag was cut short (recorder killed): only its complete chunks were read."""


class DamagedBagError(BagError):
    """A bag holds records that fail their checksum (or structure); by default nothing of it is
    used.

    Attributes:
        damage: the damaged parts (:class:`.damage.Damage`).
    """

    def __init__(self, message: str, damage: list[Damage]) -> None:
        self.damage = list(damage)
        super().__init__(message)


class MixedRunsError(BagError):
    """The files of one bag directory belong to different runs (or one has no run identity)."""


class DamagedBagWarning(UserWarning):
    """A damaged bag was read on its intact chunks only (asked for), or a record without data
    failed its CRC."""
