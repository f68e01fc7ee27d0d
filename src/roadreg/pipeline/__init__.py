"""End to end: register one photo (`register`, `register_files`) or a manifest of cameras (`run_batch`)."""
from roadreg.pipeline.batch import read_manifest, run_batch
from roadreg.pipeline.files import RegisterRun, parse_position, register_files
from roadreg.pipeline.register import RegisterOptions, Registration, register

__all__ = ["RegisterOptions", "RegisterRun", "Registration", "parse_position", "read_manifest", "register",
           "register_files", "run_batch"]
