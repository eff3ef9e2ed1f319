#!/usr/bin/env bash
# One device call of the paper-scale run: advances the pipeline (GPU defaults unless flags say
# otherwise) in $RUN for at most $BUDGET seconds and hands the whole run folder back under
# $OUT, so that the next call, carrying it in, resumes where this one stopped. Every stage of
# the pipeline is resumable (datasets commit per batch, training checkpoints every
# --checkpoint-every steps), so a call that ends mid-stage loses at most one checkpoint interval.
#
#   here, once:       ../shared/tools/device-wheels .whl -- $(cat bench/gpu-wheels.txt)
#   each device call: carry [".whl", "runs/gpu"] (on a warm machine, whose /tmp/site holds the
#                     installed wheels, ["runs/gpu"] alone: the 64 MiB limit),
#                     command: COMMIT=<git rev-parse --short HEAD here> bash scripts/gpu_stage.sh [pipeline flags]
#   a cold machine whose call cannot carry both (wheels 44 MB + a run folder past ~20 MB):
#                     carry [".whl"], command: INSTALL_ONLY=1 bash scripts/gpu_stage.sh; then,
#                     while it stays warm, carry ["runs/gpu"] alone
#   back here:        cat FILES_AT/run.tar.part-* | tar -x      (restores runs/gpu)
#   finally:          python -m mjx_preafford.report --run runs/gpu --out results/gpu
#
# The pipeline's own --stages picks a subset (e.g. --stages grasp_model); RUN=runs/gpu_staged
# keeps a second schedule apart. The wheels (47 MB) and the run folder travel together in the
# 64 MiB a call may carry: datasets hold no stored clouds, so the folder stays small; the script
# prints its size so the next call knows whether it still fits.
set -uo pipefail
OUT=${OUT:-out}
RUN=${RUN:-runs/gpu}
BUDGET=${BUDGET:-540}
WHEELS=${WHEELS:-.whl}  # WHEELS=none: use the installed packages (a toy run on this machine)
mkdir -p "$OUT" "$RUN"
if [ -f /tmp/site/.installed ]; then  # a warm machine keeps what an earlier call installed: carry the run alone
  export PYTHONPATH=/tmp/site:$PWD
elif [ -d "$WHEELS" ]; then
  # the wheels may come in parts (.whl/p1, .whl/p2: bench/run_gpu.sh's layout)
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site \
    $(find "$WHEELS" -type f -name '*.whl') \
    || { echo "wheel install failed"; exit 1; }
  touch /tmp/site/.installed
  export PYTHONPATH=/tmp/site:$PWD
else
  export PYTHONPATH=$PWD
fi
export PYTHONUNBUFFERED=1
if [ -n "${INSTALL_ONLY:-}" ]; then
  [ -f /tmp/site/.installed ] && { echo "wheels installed in /tmp/site"; exit 0; }
  echo "no wheels installed: carry .whl"; exit 1
fi
# The device's copy of the tree carries no git history of its own code: the caller names the commit.
export MJX_PREAFFORD_COMMIT=${COMMIT:-}
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
echo "run $RUN before: $(du -sh "$RUN" | cut -f1)"
# SIGINT first: the stage stops like a Ctrl-C (its last committed batch or checkpoint stands).
timeout --signal=INT --kill-after=30 "$BUDGET" python3 -m mjx_preafford.pipeline --out "$RUN" "$@" 2>&1 \
  | tr '\r' '\n' | grep -v "import warp\|import mujoco_warp" | awk 'NR % 20 == 1 || !/it\/s|rec\/s|ep\/s/' > "$OUT/stage.log"
rc=${PIPESTATUS[0]}
tail -n 40 "$OUT/stage.log"
# Training keeps its two newest states; the stage stopped cleanly (SIGINT), so the newest is
# whole and the older one only weighs on the next call's carry.
for d in "$RUN"/*/state; do
  [ -d "$d" ] && ls -d "$d"/[0-9]* 2>/dev/null | sort | head -n -1 | xargs -r rm -rf
done
# A call returns at most 8 files of 16 MiB, no deeper than 2 folders: the run folder (zarr
# chunks and checkpoints lie deeper) comes back as one tar in 15 MiB parts.
tar -c "$RUN" | split -b 15m -d - "$OUT/run.tar.part-"
ls -l "$OUT"/run.tar.part-*
echo "pipeline exit $rc (124: stopped at the budget, resume with the same call); run $RUN after: $(du -sh "$RUN" | cut -f1)"
