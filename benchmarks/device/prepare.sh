#!/usr/bin/env bash
# Run here, in the repository root, before GPU runs on the lent machine (which has no package index and takes at
# most 64 MiB of working tree a call). Makes, all ignored by git:
#   .device-warp/part1, part2  warp-lang's GPU build in two parts (../shared/tools/warp-for-device.sh)
#   .whl/                      the wheels that machine lacks (laspy, lazrs)
#   .device-ref/               the reference renderer for bench_render.py (not part of the project)
# Then, with the three ONNX models other than xfeat.onnx moved out of data/models for the calls (the tree limit),
# call 1: carry [".device-warp/part1"], `bash .device-warp/part1/stage.sh`; call 2 at once (the machine goes back
# after 30 s idle): carry [".device-warp/part2", ".whl", ".device-ref"], `bash benchmarks/device/gpu.sh`.
# For the real dense map's registration there (gpu_real.sh), also `python benchmarks/device/pack_real.py hku-mlcc
# .device-real` here, and carry ".device-real" in call 2; to time an earlier commit's library in the same call,
# `python benchmarks/device/pack_baseline.py COMMIT .device-baseline`, carry ".device-baseline" too and run
# `BASELINE=.device-baseline bash benchmarks/device/gpu_real.sh`.
set -euo pipefail
cd "$(dirname "$0")/../.."
for d in /.device-warp/ /.whl/ /.device-ref/ /.device-real/ /.device-baseline/; do
  grep -qxF "$d" .git/info/exclude 2>/dev/null || echo "$d" >> .git/info/exclude
done
WARP_VERSION="${WARP_VERSION:-1.20.1}" bash ../shared/tools/warp-for-device.sh
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
  -d .whl "laspy==2.6.1" "lazrs==0.8.2"
mkdir -p .device-ref && cp ../shared/bench/reference_render.py .device-ref/
du -sh .device-warp/part1 .device-warp/part2 .whl .device-ref
