#!/usr/bin/env bash
# Full-size `stylize bench` on a machine with an NVIDIA GPU (and no network), for
# BENCHMARKS.md. Not run by the tests or CI.
#
# Prepare once on the development machine, in the repository root (BENCHMARKS.md, "GPU run"):
#   .gl/   Debian's libegl1, libglvnd0, libgl1, libopengl0, libglx0, libgles2 .debs (EGL loader)
#   .whl/  cp312 manylinux x86-64 wheels of moderngl, glcontext and OpenImageIO (the machine's
#          image already has numpy and opencv-python-headless, and no network), plus tqdm and
#          setuptools 77 or later
# then copy the tree with .gl/ and .whl/ there and run `bash benchmarks/gpu_run.sh` (about
# 9 minutes). Results land in $OUT, when set, or ./bench-gpu.
set -euo pipefail

OUT=${OUT:-bench-gpu}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1

# EGL: the NVIDIA driver's vendor file is under /usr/local/nvidia on these machines.
if compgen -G ".gl/*.deb" > /dev/null; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
fi
vendor=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
if [ -f "$vendor" ]; then
    export __EGL_VENDOR_LIBRARY_FILENAMES="$vendor"
fi

# Python packages: the carried wheels, then stylize itself (setuptools is on the image;
# --no-build-isolation because nothing can be fetched there).
site=/tmp/stylize-site
if compgen -G ".whl/*.whl" > /dev/null; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
        --target "$site" .whl/*.whl
fi
# The carried setuptools (77 or later reads the SPDX licence) builds stylize.
export PYTHONPATH="$site${PYTHONPATH:+:$PYTHONPATH}"
python3 -m pip install -q --no-index --no-deps --no-build-isolation --no-compile \
    --no-cache-dir --upgrade --target "$site" .

python3 -m stylize doctor 2>&1 | tee "$OUT/doctor.txt" || true
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv 2>&1 \
    | tee "$OUT/gpu.txt" || true

# Paper sizes: Fig. 5 at 1920x1080, Table 1 at 2048x2048; GL timer queries (GL_TIME_ELAPSED);
# nine timed samples per row (each of draws lasting 25 ms) for steadier medians.
# No --plot: the GPU machine may lack matplotlib; draw fig5-gpu.png back here with
# stylize.benchmark.plot_from_report("bench-gpu.json", "fig5-gpu.png").
timeout 480 python3 -m stylize bench --repeats 9 \
    --json "$OUT/bench-gpu.json" | tee "$OUT/bench-gpu.md"
