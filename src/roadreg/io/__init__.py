"""Readers and writers: clouds, cameras, poses, images (atomic writes throughout)."""
from roadreg.io.cameras import read_camera, write_camera
from roadreg.io.clouds import read_cloud, write_cloud
from roadreg.io.images import read_image
from roadreg.io.poses import read_pose, write_pose

__all__ = ["read_camera", "read_cloud", "read_image", "read_pose", "write_camera", "write_cloud", "write_pose"]
