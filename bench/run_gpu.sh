#!/usr/bin/env bash
# Every GPU benchmark in one device call (under 10 minutes), results under $OUT.
#   On this machine, once:  ../shared/tools/device-wheels .whl -- $(cat bench/gpu-wheels.txt)
#   Device call: carry [".whl"], command: bash bench/run_gpu.sh [rollouts camera networks collect first-batch solver compile-cache data-parallel explore push-decision engines-smoke engines]
#   (engines needs warp-lang staged first: bench/bench_engines.py's docstring)
# Each benchmark gets a time budget so the whole call ends inside the 10-minute limit.
set -uo pipefail
OUT=${OUT:-out}
mkdir -p "$OUT"
if [ -d .whl ]; then
  # The wheels carried in this call (.whl/*.whl, or a part of them in .whl/<part>/ when they and
  # warp-lang's parts exceed one call's 64 MiB), added to what earlier calls on the same warm
  # machine installed: pip --target skips a package folder that exists (mujoco-mjx's wheel
  # creates mujoco/mjx before mujoco's own wheel comes), so each call installs into a fresh
  # folder and copies it over.
  rm -rf /tmp/site_part
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site_part \
    $(find .whl -name '*.whl') || { echo "wheel install failed"; exit 1; }
  mkdir -p /tmp/site && cp -r /tmp/site_part/. /tmp/site/ && touch /tmp/site/.installed
  export PYTHONPATH=/tmp/site:$PWD
elif [ -f /tmp/site/.installed ]; then  # a later call on the same warm machine
  export PYTHONPATH=/tmp/site:$PWD
else
  export PYTHONPATH=$PWD
fi
# warp-lang for the warp engine, staged in two calls by ../shared/tools/device-warp (see
# bench/bench_engines.py): once both parts are in $HOME/warpstage, unpack them into $HOME/site.
if [ -f $HOME/warpstage/warp.part.01 ] && [ ! -d $HOME/site/warp ]; then
  cat $HOME/warpstage/warp.part.* | python3 -c "import os, sys, tarfile; \
    tarfile.open(fileobj=sys.stdin.buffer, mode='r|xz').extractall(os.path.expanduser('~/site'))" || echo "warp unpack failed"
fi
[ -d $HOME/site/warp ] && export PYTHONPATH=$HOME/site:$PYTHONPATH
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
which=${*:-rollouts camera networks}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
[ "$which" = install ] || python3 -c "import jax, mujoco; print('jax', jax.__version__, jax.devices(), 'mujoco', mujoco.__version__)"
for b in $which; do
  case $b in
    rollouts) timeout ${ROLLOUT_TIMEOUT:-420} python3 bench/bench_rollouts.py --budget-s ${ROLLOUT_BUDGET:-330} ${ROLLOUT_ARGS:---geoms 1 4 8 --batches 4096} --json "$OUT/rollouts.json" 2>&1 | grep -v "import warp" | tee "$OUT/rollouts.log" ;;
    camera)   [ -f bench/bench_camera.py ] && timeout ${CAM_TIMEOUT:-120} python3 bench/bench_camera.py ${CAMERA_ARGS:---compare-ray} --json "$OUT/camera.json" 2>&1 | tee "$OUT/camera.log" ;;
    networks-smoke) [ -f bench/bench_networks.py ] && timeout 120 python3 bench/bench_networks.py --smoke 2>&1 | tee "$OUT/networks_smoke.log" ;;
    networks) [ -f bench/bench_networks.py ] && timeout ${NET_TIMEOUT:-180} python3 bench/bench_networks.py ${NET_ARGS:-} --json "$OUT/networks.json" 2>&1 | tee "$OUT/networks.log" ;;
    compile-cache) timeout ${CACHE_TIMEOUT:-300} python3 bench/bench_compile_cache.py ${CACHE_ARGS:---batch 4096} --json "$OUT/compile_cache.json" 2>&1 | grep -v "import warp" | tee "$OUT/compile_cache.log" ;;
    first-batch) timeout ${FIRST_TIMEOUT:-150} python3 bench/bench_first_batch.py ${FIRST_ARGS:---batch 4096} --json "$OUT/first_batch.json" 2>&1 | grep -v "import warp" | tee "$OUT/first_batch.log" ;;
    solver)   timeout ${SOLVER_TIMEOUT:-360} python3 bench/bench_solver.py --budget-s ${SOLVER_BUDGET:-270} ${SOLVER_ARGS:---batch 4096} --json "$OUT/solver.json" 2>&1 | grep -v "import warp" | tee "$OUT/solver.log" ;;
    data-parallel) timeout ${DP_TIMEOUT:-480} python3 bench/bench_data_parallel.py ${DP_ARGS:---render-per-device 256} --json "$OUT/data_parallel.json" 2>&1 | tee "$OUT/data_parallel.log" ;;
    collect)  [ -f bench/bench_collect.py ] && timeout ${COLLECT_TIMEOUT:-300} python3 bench/bench_collect.py ${COLLECT_ARGS:-} --json "$OUT/collect.json" 2>&1 | tee "$OUT/collect.log" ;;
    explore)  timeout ${EXPLORE_TIMEOUT:-180} python3 bench/bench_explore.py ${EXPLORE_ARGS:---resolution 448 --points 8192 --top-points 10 --proposals 10} --json "$OUT/explore.json" 2>&1 | grep -v "import warp" | tee "$OUT/explore.log" ;;
    push-decision) timeout ${PUSH_DECISION_TIMEOUT:-240} python3 bench/bench_push_decision.py ${PUSH_DECISION_ARGS:---paper-nets --points 8192 --top-points 10 --proposals 10 --batch 256} --json "$OUT/push_decision.json" 2>&1 | tee "$OUT/push_decision.log" ;;
    engines-smoke) timeout ${ENGINES_SMOKE_TIMEOUT:-240} python3 bench/bench_engines.py --smoke --engines mjx c 2>&1 | grep -v "import warp" | tee "$OUT/engines_smoke.log" ;;
    engines)  timeout ${ENGINES_TIMEOUT:-540} python3 bench/bench_engines.py --budget-s ${ENGINES_BUDGET:-420} ${ENGINES_ARGS:---batches 4096} --json "$OUT/engines.json" 2>&1 | grep -v "import warp" | tee "$OUT/engines.log" ;;
    install) echo "wheels installed into /tmp/site" ;;  # a staging call: nothing to run yet
    *) echo "unknown benchmark $b" ;;
  esac
done
