"""Matcher names -> matchers; 'auto' takes the best learned matcher whose model loads, else SIFT."""
from __future__ import annotations

import logging

from roadreg.errors import InputError, ModelError
from roadreg.match.base import Matcher

log = logging.getLogger(__name__)
MATCHERS = ("auto", "xfeat", "sift", "aliked-lightglue")


def make_matcher(name: str = "auto") -> Matcher:
    """The matcher called `name`; raises ModelError if its model is unusable.

    'auto' prefers XFeat (on real renders it matched as well as ALIKED + LightGlue or better, at a tenth
    of the time), then ALIKED + LightGlue, then SIFT."""
    from roadreg.match.aliked_lightglue import AlikedLightGlueMatcher
    from roadreg.match.sift import SiftMatcher
    from roadreg.match.xfeat import XFeatMatcher

    if name not in MATCHERS:
        raise InputError(f"unknown matcher {name!r}; expected one of {', '.join(MATCHERS)}")
    learned = {"xfeat": XFeatMatcher, "aliked-lightglue": AlikedLightGlueMatcher}
    if name == "sift":
        return SiftMatcher()
    if name in learned:
        return learned[name]()
    for make in learned.values():
        try:
            return make()
        except ModelError as exc:
            log.warning("learned matcher unavailable (%s)", exc)
    log.warning("falling back to SIFT")
    return SiftMatcher()
