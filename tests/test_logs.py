"""Log lines name their sequence; a sequence's own warnings reach its report row."""

import logging

from pipeline.logs import FORMAT, SequenceFilter, sequence_context


def _capture():
    records = []
    handler = logging.Handler()
    handler.emit = records.append
    handler.addFilter(SequenceFilter())
    logging.getLogger().addHandler(handler)
    return records, handler


def test_every_line_names_the_sequence_it_was_logged_in():
    records, handler = _capture()
    log = logging.getLogger("pipeline.test")
    try:
        with sequence_context("soft/cell1"):
            log.warning("inside")
        log.warning("outside")
    finally:
        logging.getLogger().removeHandler(handler)
    formatted = [logging.Formatter(FORMAT).format(r) for r in records]
    assert formatted == ["WARNING [soft/cell1] pipeline.test: inside", "WARNING [-] pipeline.test: outside"]


def test_only_the_projects_warnings_of_that_sequence_are_collected():
    with sequence_context("a/1") as outer:
        logging.getLogger("pipeline.stage").warning("flow may be biased")
        logging.getLogger("pipeline.stage").info("not a warning")
        logging.getLogger("trackpy").warning("third-party chatter")
        with sequence_context("a/2") as inner:
            logging.getLogger("pipeline.stage").warning("other sequence")
    assert outer == ["flow may be biased"] and inner == ["other sequence"]
