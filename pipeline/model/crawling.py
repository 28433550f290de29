"""Compatibility module: the crawling solver lives in :mod:`pipeline.crawling`."""

from ..crawling import *  # noqa: F401,F403
from ..crawling import __all__  # noqa: F401
