"""Compatibility module: ``pipeline predict`` lives in :mod:`pipeline.crawling.predict`."""

from .crawling.predict import add_arguments, main  # noqa: F401
