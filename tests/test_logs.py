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


def test_third_party_debug_chatter_is_capped_at_warning_even_with_vv():
    from pipeline.logs import CHATTY, configure

    root = logging.getLogger()
    saved = root.level, list(root.handlers), {n: logging.getLogger(n).level for n in CHATTY}
    try:
        configure(2)  # -vv
        assert logging.getLogger("pipeline.stages.beads").getEffectiveLevel() == logging.DEBUG
        assert "numba" in CHATTY
        assert all(logging.getLogger(f"{n}.core").getEffectiveLevel() == logging.WARNING for n in CHATTY)
    finally:
        root.setLevel(saved[0])
        root.handlers[:] = saved[1]
        for name, level in saved[2].items():
            logging.getLogger(name).setLevel(level)
        logging.captureWarnings(False)
