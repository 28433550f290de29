"""Exceptions of the crawling solver (plain Python classes; the CLI translates them)."""


class NoTravelingWave(ArithmeticError):
    """No traveling wave was found (root search failed, singular operator, BVP failure)."""
