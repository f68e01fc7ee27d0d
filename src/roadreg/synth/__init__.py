"""Synthetic roadside scenes with exact ground truth: a drone survey cloud and a camera photo that
does not come from roadreg's renderer (the analytic scene is ray-cast with its own lighting and
camera effects)."""
from roadreg.synth.folder import make_scene, write_scene
from roadreg.synth.presets import PRESETS
from roadreg.synth.scene import SynthOptions, SynthScene, generate_scene

__all__ = ["PRESETS", "SynthOptions", "SynthScene", "generate_scene", "make_scene", "write_scene"]
