"""Initial guess of the camera pose from a rough position: rendered views, matching, robust PnP."""
from roadreg.initial.options import InitialGuessOptions
from roadreg.initial.search import InitialGuess, initial_guess
from roadreg.initial.up import detect_up

__all__ = ["InitialGuess", "InitialGuessOptions", "detect_up", "initial_guess"]
