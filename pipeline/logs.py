"""Log lines that name their sequence, and the warnings that bear on a result.

Every record logged while a sequence is analysed carries that sequence's name
(``record.sequence``, ``-`` outside any), so that interleaved lines of
parallel jobs can be told apart. :func:`sequence_context` also collects the
warnings of the project's own loggers, for the report row of that sequence.
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
from typing import Iterator

_SEQUENCE: contextvars.ContextVar[str] = contextvars.ContextVar("pipeline_sequence", default="-")
_COLLECTED: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("pipeline_warnings", default=None)
#: Format of the command line's log lines.
FORMAT = "%(levelname)s [%(sequence)s] %(name)s: %(message)s"
#: Third-party loggers whose debug output floods a run (numba logs every
#: compilation step at DEBUG); capped at WARNING whatever the verbosity.
CHATTY = ("numba", "matplotlib", "PIL", "fontTools", "asyncio", "h5py")


class SequenceFilter(logging.Filter):
    """Adds ``record.sequence``: the sequence being analysed, or ``-``."""

    def filter(self, record: logging.LogRecord) -> bool:
        record.sequence = _SEQUENCE.get()
        return True


class _Collector(logging.Handler):
    """Keeps the messages of the project's warnings logged in one context."""

    def __init__(self, messages: list[str]) -> None:
        super().__init__(level=logging.WARNING)
        self.messages = messages

    def emit(self, record: logging.LogRecord) -> None:
        if _COLLECTED.get() is self.messages and record.name.split(".")[0] == "pipeline":
            self.messages.append(record.getMessage())


@contextlib.contextmanager
def sequence_context(name: str) -> Iterator[list[str]]:
    """Name ``name`` in every log line within, and collect its warnings.

    Yields
    ------
    list of str
        The messages of the warnings that the project's loggers emit inside
        the context (third-party warnings are not collected).
    """
    collected: list[str] = []
    tokens = _SEQUENCE.set(name), _COLLECTED.set(collected)
    collector = _Collector(collected)
    root = logging.getLogger()
    root.addHandler(collector)
    try:
        yield collected
    finally:
        root.removeHandler(collector)
        _SEQUENCE.reset(tokens[0])
        _COLLECTED.reset(tokens[1])


def configure(verbosity: int) -> None:
    """Set up logging for the command line: 0 warnings, 1 info, 2 debug."""
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(max(verbosity, 0), 2)]
    handler = logging.StreamHandler()
    handler.setFormatter(logging.Formatter(FORMAT))
    handler.addFilter(SequenceFilter())
    logging.basicConfig(level=level, handlers=[handler], force=True)
    logging.captureWarnings(True)
    for name in CHATTY:
        logging.getLogger(name).setLevel(max(level, logging.WARNING))
