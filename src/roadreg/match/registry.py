"""Matcher names -> matchers; 'auto' takes the best learned matcher whose model loads, else SIFT."""
from __future__ import annotations

import logging

from roadreg.errors import InputError, ModelError

log = logging.getLogger(__name__)
MATCHERS = ("auto", "xfeat", "sift", "aliked-lightglue")


def make_matcher(name: str = "auto"):
    """A matcher with `features(gray, mask)` and `match(f0, f1)`; raises ModelError if its model is unusable."""
    from roadreg.match.sift import SiftMatcher
    from roadreg.match.xfeat import XFeatMatcher

    if name not in MATCHERS:
        raise InputError(f"unknown matcher {name!r}; expected one of {', '.join(MATCHERS)}")
    if name == "sift":
        return SiftMatcher()
    if name == "xfeat":
        return XFeatMatcher()
    if name == "aliked-lightglue":
        raise ModelError("ALIKED + LightGlue is not exported in this build yet; use --matcher xfeat or sift")
    try:
        return XFeatMatcher()
    except ModelError as exc:
        log.warning("learned matcher unavailable (%s); falling back to SIFT", exc)
        return SiftMatcher()
