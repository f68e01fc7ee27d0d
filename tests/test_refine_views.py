"""Refinement by pooled views: the jittered poses, the reprojection Jacobian, convergence on a geometry-only
cloud, and failure with a reason."""
import dataclasses

import numpy as np
import pytest

from roadreg.errors import InputError
from roadreg.pose import Pose, se3_exp
from roadreg.refine import RefineOptions, refine
from roadreg.refine.views import jittered_poses, reprojection_jacobian


def test_jittered_poses_spread_around_the_start_as_asked():
    start = Pose.from_heading(np.array([10.0, -4.0, 6.0]), 30.0, 12.0, 0.0)
    poses = jittered_poses(start, 400, 0.15, 1.5, seed=3)
    assert len(poses) == 400 and poses[0] is start
    offsets = np.array([p.centre_world - start.centre_world for p in poses[1:]])
    angles = np.array([p.rotation_error_deg(start) for p in poses[1:]])
    # normal per axis: the centre moves by N(0, 0.15 m) per axis, the rotation angle has RMS sqrt(3) x 1.5 deg
    assert np.allclose(offsets.std(axis=0), 0.15, rtol=0.15) and np.allclose(offsets.mean(axis=0), 0.0, atol=0.03)
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(np.sqrt(3) * 1.5, rel=0.1)
    again = jittered_poses(start, 400, 0.15, 1.5, seed=3)
    assert all(np.array_equal(a.T_cam_from_world, b.T_cam_from_world) for a, b in zip(poses, again))
    other = jittered_poses(start, 2, 0.15, 1.5, seed=4)
    assert not np.allclose(other[1].T_cam_from_world, poses[1].T_cam_from_world)


def test_reprojection_jacobian_matches_finite_differences(rng):
    from roadreg.camera import Camera

    camera = Camera(1280, 720, np.array([[900.0, 0, 640], [0, 905.0, 360], [0, 0, 1]]), np.zeros(0))
    T = Pose.from_heading(np.array([1.0, 2.0, 5.0]), 40.0, 15.0, 0.0).T_cam_from_world
    xyz = (np.linalg.inv(T) @ np.c_[rng.uniform([-8, -4, 5], [8, 4, 40], (50, 3)), np.ones(50)].T).T[:, :3]

    def pixels(delta):
        Td = se3_exp(delta) @ T
        return camera.project(xyz @ Td[:3, :3].T + Td[:3, 3])[0].ravel()

    J = reprojection_jacobian(T, xyz, camera)
    h = 1e-6
    numeric = np.stack([(pixels(h * e) - pixels(-h * e)) / (2 * h) for e in np.eye(6)], 1)
    assert J.shape == (100, 6)
    assert np.allclose(J, numeric, rtol=1e-5, atol=1e-3)


def test_pooled_views_bring_a_geometry_only_pose_back(shaded_scene):
    s, renderer, photo, start = shaded_scene
    assert start.rotation_error_deg(s.pose) > 0.99 and start.centre_error_m(s.pose) > 0.18
    out = refine(renderer, s.camera, photo, start, RefineOptions(method="views", views=4, views_features=False))
    assert out.success, out.reason
    # from 1 deg / 0.19 m: measured 0.082 deg / 0.025 m from 3,347 inliers of 4 views (2.6 px RMS: keypoints of
    # XFeat's grid); one view alone ends 0.2-0.4 deg off
    assert out.pose.rotation_error_deg(s.pose) < 0.2 and out.pose.centre_error_m(s.pose) < 0.06
    assert out.samples > 2000 and out.inlier_fraction > 0.6 and out.rms_px < 3.5
    assert 0 < out.sigma_rot_deg < 0.05 and 0 < out.sigma_trans_m < 0.02
    assert set(out.timings_s) == {"refine"}


def test_pooled_views_that_move_far_start_another_round_from_their_pose(shaded_scene, monkeypatch):
    """A round that moves the pose more than views_settle_deg is followed by one from its pose, and the pose of
    the round that settles stands, measured against that round's start by the move bound. With no round left,
    a pose that still moves is a failure that left the start."""
    import importlib

    s, renderer, photo, start = shaded_scene
    views = importlib.import_module("roadreg.refine.views")
    centres = []
    real_round = views._pooled_round

    def recording_round(renderer, cam, matcher, photo_features, centre, threshold_px, opts):
        centres.append(centre)
        return real_round(renderer, cam, matcher, photo_features, centre, threshold_px, opts)

    monkeypatch.setattr(views, "_pooled_round", recording_round)
    base = RefineOptions(method="views", views=4, views_features=False)
    one = refine(renderer, s.camera, photo, start, base)
    assert one.success and one.rounds == 1 and one.started_from is None and centres == [start]
    # the start is 1 deg off: with 0.5 deg to settle, the first round (it moved 0.97 deg) needs a second (0.02 deg)
    centres.clear()
    opts = dataclasses.replace(base, views_settle_deg=0.5, max_move_deg=0.6)
    two = refine(renderer, s.camera, photo, start, opts)
    assert two.success, two.reason
    assert two.rounds == 2 and len(centres) == 2 and centres[0] is start
    assert np.array_equal(centres[1].T_cam_from_world, one.pose.T_cam_from_world)
    assert two.started_from is centres[1] and two.pose.rotation_error_deg(start) > 0.6  # beyond the bound from start
    assert two.pose.rotation_error_deg(s.pose) < 0.2 and two.pose.centre_error_m(s.pose) < 0.06
    stuck = refine(renderer, s.camera, photo, start, dataclasses.replace(opts, views_rounds=1))
    assert not stuck.success and stuck.pose is None and stuck.left_start and stuck.rounds == 1
    assert stuck.reason.startswith("pooled views: the pose does not settle: the round moved it 1.0 deg")


def test_pooled_views_end_with_the_feature_metric_alignment(shaded_scene):
    s, renderer, photo, start = shaded_scene
    out = refine(renderer, s.camera, photo, start, RefineOptions(method="views", views=4))
    assert out.success, out.reason
    # measured 0.052 deg / 0.015 m (the PnP alone 0.082 deg / 0.025 m); the report is the alignment's: its samples
    # and their misalignment in px
    assert out.pose.rotation_error_deg(s.pose) < 0.1 and out.pose.centre_error_m(s.pose) < 0.04
    assert 0 < out.timings_s["features"] < out.timings_s["refine"]
    assert out.samples > 3000 and out.inlier_fraction > 0.9 and out.rms_px < 2.0
    # the 1-sigma is the larger of the alignment's (measured 0.014 deg / 0.004 m) and the PnP's (0.020 / 0.006)
    pnp = refine(renderer, s.camera, photo, start, RefineOptions(method="views", views=4, views_features=False))
    assert out.sigma_rot_deg == pytest.approx(pnp.sigma_rot_deg)
    assert out.sigma_trans_m == pytest.approx(pnp.sigma_trans_m)


def test_pooled_views_fail_with_a_reason(shaded_scene):
    s, renderer, photo, start = shaded_scene
    few = refine(renderer, s.camera, photo, start, RefineOptions(method="views", views=1, work_side=480,
                                                                   views_min_inliers=100_000))
    assert not few.success and few.pose is None and "PnP inliers" in few.reason and "need 100000" in few.reason
    blank = np.full(photo.shape, 0.5, np.float32)
    none = refine(renderer, s.camera, blank, start, RefineOptions(method="views", views=1, work_side=480))
    assert not none.success and none.pose is None and none.reason.startswith("pooled views:")


def test_views_options_are_checked():
    with pytest.raises(InputError, match="views >= 1"):
        RefineOptions(views=0)
    with pytest.raises(InputError, match="jitters"):
        RefineOptions(views_jitter_deg=-1.0)
    with pytest.raises(InputError, match="unknown matcher"):
        RefineOptions(views_matcher="superglue")
    with pytest.raises(InputError, match="views_min_inliers"):
        RefineOptions(views_min_inliers=3)
    with pytest.raises(InputError, match="views_pnp_runs >= 1, got 8.0, 100, 0"):
        RefineOptions(views_pnp_runs=0)
    with pytest.raises(InputError, match="views_rounds >= 1, got 2.0, 0.0, 3"):
        RefineOptions(views_settle_m=0.0)
    with pytest.raises(InputError, match="views_rounds >= 1, got 2.0, 0.75, 0"):
        RefineOptions(views_rounds=0)


def test_registration_keeps_the_pooled_views_pose_on_its_own_evidence(shaded_scene, monkeypatch):
    """For a cloud without colour or intensity registration refines with pooled views and keeps their pose
    even where the local NCC check would turn it down: shaded views score as low at the truth as off it."""
    import importlib

    from roadreg.initial import InitialGuess
    from roadreg.pipeline import RegisterOptions, register

    s, renderer, photo, start = shaded_scene
    reg_module = importlib.import_module("roadreg.pipeline.register")
    monkeypatch.setattr(reg_module, "initial_guess", lambda *a, **k: InitialGuess(True, None, start, inliers=80))
    # the start's view would score far better than the refined pose's
    monkeypatch.setattr(reg_module._SimilarityCheck, "__call__", lambda self, pose, opts: 0.9 if pose is start else 0.1)
    out = register(renderer, s.camera, photo, s.pose.centre_world,
                   RegisterOptions(refine=RefineOptions(method="photometric", views=4)))
    assert out.success and out.stage == "refine" and out.refinement.samples > 2000 and out.refinement.success
    assert out.similarity == 0.1  # reported for the pose kept
    assert out.pose.rotation_error_deg(s.pose) < 0.2 < start.rotation_error_deg(s.pose)


def test_pooled_views_keep_their_pose_without_xfeat(shaded_scene, monkeypatch):
    """Without the XFeat model the pooled views match with another network, and the alignment, which needs
    XFeat's dense map, is left out: the PnP's pose is returned, not an error."""
    import importlib

    from roadreg.errors import ModelError

    def missing(*args, **kwargs):
        raise ModelError("model file not found", "xfeat.onnx")

    monkeypatch.setattr(importlib.import_module("roadreg.refine.features"), "XFeatMatcher", missing)
    s, renderer, photo, start = shaded_scene
    out = refine(renderer, s.camera, photo, start, RefineOptions(method="views", views=2))
    assert out.success, out.reason
    assert set(out.timings_s) == {"refine"} and out.rms_px > 2.0  # the PnP's report: keypoints on XFeat's grid
    assert out.pose.rotation_error_deg(s.pose) < 0.3
