"""Several topics of one bag read in one pass (raw CDR, decoded on demand): what the
:mod:`.trial_bags` readers take in place of a path when one bag is read for several arrays
(``evaluate``)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from .errors import BagError
from .reader import BagReader, TopicData


class BagTopics:
    """The messages of ``topics`` (those the bag has) of the bag at ``path``, its topic list
    and metadata, read once; ``str()`` is the path (for messages)."""

    def __init__(self, path, topics: Iterable[str]):
        with BagReader(path) as bag:
            self.path = Path(bag.path)
            self.topics = {t.name: (t.type, t.message_count) for t in bag.topics.values()}
            self._metadata = bag.metadata()
            self._data = bag.raw_topics([t for t in dict.fromkeys(topics) if t in bag.topics])

    def __str__(self) -> str:
        return str(self.path)

    def __fspath__(self) -> str:
        return str(self.path)

    def metadata(self, name: str) -> dict:
        """The metadata record ``name`` ({} if none)."""
        return self._metadata.get(name, {})

    def topic(self, name: str) -> TopicData:
        """The messages of ``name`` (BagError if the bag has no such topic or it was not
        read)."""
        if name not in self.topics:
            have = ", ".join(sorted(self.topics)) or "none"
            raise BagError(f"{self.path} has no topic {name} (topics: {have})")
        if name not in self._data:
            raise BagError(f"{self.path}: topic {name} was not read with the others")
        return self._data[name]
