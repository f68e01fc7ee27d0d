"""GPU machine only (benchmarks/device/setup.sh puts it on the path): that image's opencv-python-headless has
lacked cv2.undistortPointsIter, which roadreg.camera uses. This fills it with undistortPoints, whose five fixed
iterations left 1.5 px at a synthetic camera's corner (stop 35), then Gauss-Newton steps on projectPoints until
the points project back within 1e-6 px (the real function: 100 iterations or 1e-12)."""
try:
    import cv2
    import numpy as np

    def _undistort_points_iter(src, K, dist, R, P, criteria):
        uv = np.asarray(src, np.float64).reshape(-1, 2)
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, dist).reshape(-1, 2)

        def pixels(p):
            img, _ = cv2.projectPoints(np.c_[p, np.ones(len(p))].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, dist)
            return img.reshape(-1, 2)

        eps = 1e-7
        for _ in range(20):
            r = pixels(xy) - uv
            todo = np.flatnonzero(np.isfinite(r).all(1) & (np.linalg.norm(r, axis=1) > 1e-6))
            if todo.size == 0:
                break
            p = xy[todo]
            J = np.stack([(pixels(p + [eps, 0]) - pixels(p - [eps, 0])) / (2 * eps),
                          (pixels(p + [0, eps]) - pixels(p - [0, eps])) / (2 * eps)], axis=2)
            ok = np.abs(np.linalg.det(J)) > 1e-12
            xy[todo[ok]] = p[ok] - np.linalg.solve(J[ok], r[todo[ok]][:, :, None])[:, :, 0]
        return xy.reshape(-1, 1, 2)

    if not hasattr(cv2, "undistortPointsIter"):
        cv2.undistortPointsIter = _undistort_points_iter
except ImportError:
    pass
