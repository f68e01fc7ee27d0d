"""Feature matchers between a photo and rendered views: `make_matcher("auto" | "xfeat" | "aliked-lightglue" | "sift")`."""
from roadreg.match.base import Features, Matcher, Matches, mutual_nearest
from roadreg.match.registry import MATCHERS, make_matcher

__all__ = ["MATCHERS", "Features", "Matcher", "Matches", "make_matcher", "mutual_nearest"]
