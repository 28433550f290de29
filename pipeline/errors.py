"""Errors meant for the user: each message names the file or the data at fault."""


class PipelineError(Exception):
    """Base of the errors that are reported to the user without a traceback."""


class InputError(PipelineError):
    """The experiment's files or metadata are invalid (missing, unreadable, inconsistent)."""


class AnalysisError(PipelineError):
    """The data are valid files but cannot be analysed (no cell, too few beads, ...)."""
