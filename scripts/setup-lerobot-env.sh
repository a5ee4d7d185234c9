#!/usr/bin/env bash
# Build the lerobot 0.4.4 reference environment used by the interop tests:
# LeRobotDataset (the reader) and what `lerobot-train`, `lerobot-dataset-viz`
# and `aggregate_datasets` need on CPU (the trainer tests).
#
# lerobot is the reference *reader* in tests, never a runtime dependency of
# dockrl. lerobot 0.4.4 pins torch<2.11, which would pull a multi-GB CUDA
# build, so the recipe installs a CPU torch first and lerobot without deps.
# Usage: bash scripts/setup-lerobot-env.sh [VENV_DIR]   (default .venv-lerobot)
set -euo pipefail
venv=${1:-.venv-lerobot}
py=${PYTHON:-python3}

# What the interop probe needs: torchvision only imports once its custom ops
# have schemas (CPU torch 2.13 vs torchvision 0.28), then LeRobotDataset.
check_env() {
  "$venv/bin/python" - <<'PY' 2>/dev/null
import torch
lib = torch.library.Library("torchvision", "DEF")
lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
import torchcodec  # noqa: F401
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: F401
import lerobot.scripts.lerobot_train  # noqa: F401  (diffusers, opencv, gymnasium, wandb...)
import lerobot.policies.act.modeling_act  # noqa: F401
import lerobot.policies.diffusion.modeling_diffusion  # noqa: F401
import lerobot.scripts.lerobot_dataset_viz  # noqa: F401  (rerun)
PY
}

if [ -x "$venv/bin/python" ] && check_env; then
  echo "lerobot env: $venv is ready"
  exit 0
fi
start=$(date +%s)

# torchcodec 0.13 decodes through the system's FFmpeg 5.1 libraries.
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  if ! dpkg -s libavcodec59 >/dev/null 2>&1; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libavcodec59 libavformat59 \
      libavutil57 libswscale6 libswresample4 libavdevice59 libavfilter8 >/dev/null
  fi
fi

[ -x "$venv/bin/python" ] || "$py" -m venv "$venv"
pip="$venv/bin/python -m pip"
$pip install -q --upgrade pip
$pip install -q torch==2.13.0
$pip install -q --no-deps lerobot==0.4.4
$pip install -q torchvision==0.28.0 torchcodec==0.13.0 "datasets>=4,<5" \
  "huggingface-hub>=0.34.2,<0.36" "av>=15,<16" pillow "accelerate>=1.10,<2" "numpy<2.3"
# lerobot's own runtime imports that --no-deps skipped.
$pip install -q "draccus==0.10.0" jsonlines packaging "pyarrow>=21" pandas einops \
  "imageio[ffmpeg]" termcolor "deepdiff" "rerun-sdk" 2>/dev/null || true
# The rest of lerobot 0.4.4's requirements (its METADATA, no extras), for
# lerobot-train; torch, torchvision and torchcodec stay the CPU builds above.
$pip install -q "diffusers>=0.27.2,<0.36" "huggingface-hub[cli,hf-transfer]>=0.34.2,<0.36" \
  "setuptools>=71,<81" "cmake>=3.29.0.1,<4.2" "einops>=0.8,<0.9" \
  "opencv-python-headless>=4.9,<4.13" "jsonlines>=4,<5" "packaging>=24.2,<26" \
  "pynput>=1.7.7,<1.9" "pyserial>=3.5,<4" "wandb>=0.24,<0.25" "gymnasium>=1.1.1,<2" \
  "rerun-sdk>=0.24,<0.27" "deepdiff>=7.0.1,<9" "imageio[ffmpeg]>=2.34,<3" "termcolor>=2.4,<4"
# bench/ingest.py's end-to-end peer reads the MCAP the way a user would (pure Python).
$pip install -q "mcap>=1.2" "mcap-ros2-support>=0.5"
if ! check_env; then
  echo "lerobot env: $venv was built but LeRobotDataset does not import" >&2
  exit 1
fi
echo "lerobot env: $venv built in $(( $(date +%s) - start )) s"
