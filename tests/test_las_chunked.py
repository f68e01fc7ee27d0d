"""A LAS file far larger than what is kept is read by chunks: peak memory follows the chunk, not the file."""
import tracemalloc

import laspy
import numpy as np

from roadreg.io import read_cloud
from roadreg.io.common import Crop
from roadreg.io.las import read_las


def test_chunked_crop_keeps_peak_memory_small(tmp_path):
    n_chunks, per_chunk = 20, 100_000
    path = tmp_path / "big.las"
    header = laspy.LasHeader(point_format=0, version="1.2")
    header.scales = [0.001] * 3
    header.offsets = [500000.0, 4000000.0, 0.0]
    rng = np.random.default_rng(0)
    with laspy.open(path, mode="w", header=header) as writer:
        for _ in range(n_chunks):
            rec = laspy.ScaleAwarePointRecord.zeros(per_chunk, header=header)
            rec.x = 500000.0 + rng.uniform(0, 1000, per_chunk)
            rec.y = 4000000.0 + rng.uniform(0, 1000, per_chunk)
            rec.z = rng.uniform(0, 20, per_chunk)
            writer.write_points(rec)
    full_xyz_bytes = n_chunks * per_chunk * 3 * 8  # 48 MB as float64
    centre = (500500.0, 4000500.0, 10.0)
    tracemalloc.start()
    cloud = read_las(path, crop=Crop(centre, 50.0), chunk_size=50_000)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # A 50 m sphere in a 1000 x 1000 x 20 m box keeps ~0.3 % of the points.
    assert 0 < len(cloud) < 0.01 * n_chunks * per_chunk
    assert peak < 0.25 * full_xyz_bytes, f"peak {peak / 1e6:.1f} MB for a {full_xyz_bytes / 1e6:.0f} MB file"
    whole = read_cloud(path)
    d = np.linalg.norm(whole.xyz_world - np.array(centre), axis=1)
    assert len(cloud) == int((d <= 50.0).sum())
