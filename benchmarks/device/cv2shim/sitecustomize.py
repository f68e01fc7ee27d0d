"""GPU machine only (benchmarks/device/setup.sh puts it on the path): that image's opencv-python-headless has
lacked cv2.undistortPointsIter, which roadreg.camera uses; this fills it with undistortPoints' fixed iterations."""
try:
    import cv2

    if not hasattr(cv2, "undistortPointsIter"):
        cv2.undistortPointsIter = lambda src, K, dist, R, P, criteria: cv2.undistortPoints(src, K, dist, R=R, P=P)
except ImportError:
    pass
