#!/usr/bin/env bash
# pigoal on a GPU through burn's wgpu backend, beside the PyTorch reference on the same GPU
# (issue 47): DQN and PI-Goal on Object Search and Object Manipulation `small`, 1 and 10 seeds
# as one computation (`train --seeds`), seed-steps per second of each whole run; the same runs
# of pigoal on the CPU (`flex`, one seed) and of bench/reference/pigoal_reference.py on CUDA.
#
# Two halves, because the GPU machine has no network and no Rust:
#
#   bench/gpu.sh prepare        # here: builds pigoal with --features wgpu and gathers in .gpu/
#                               # the binary (stripped, xz), the Vulkan loader (Debian's libvulkan1) and the
#                               # wheels the reference needs (pigoal's own, gymnasium)
#   bench/gpu.sh run [STEPS]    # there, with .gpu carried: prints the table (default 1500 steps)
#
# With the device tool: run(command="bash bench/gpu.sh run", carry=[".gpu"]). Each run has its
# own time limit and the whole stays under 9 minutes: what does not fit is printed as skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
CARRY=.gpu

prepare() {
  mkdir -p "$CARRY/debs" "$CARRY/wheels"
  CARGO_TARGET_DIR=target/wgpu cargo build --release -p pigoal --features wgpu
  # Stripped and compressed: the device tool carries at most 64 MiB, and the binary is 84 MB.
  strip -o "$CARRY/pigoal" target/wgpu/release/pigoal
  rm -f "$CARRY/pigoal.xz"
  xz -T2 -6 "$CARRY/pigoal"
  local apt_options=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/pigoal-apt-lists)
  mkdir -p /tmp/pigoal-apt-lists/partial
  apt-get "${apt_options[@]}" update -qq
  (cd "$CARRY/debs" && apt-get "${apt_options[@]}" download libvulkan1)
  python3 -m pip wheel --quiet --no-deps ./python -w "$CARRY/wheels"
  python3 -m pip download --quiet --no-deps --only-binary=:all: -d "$CARRY/wheels" \
    gymnasium==1.2.0 farama-notifications==0.0.4
  du -sh "$CARRY"
}

# The Vulkan loader from the carried .deb, and NVIDIA's driver file where the image keeps it.
vulkan_setup() {
  if ! ldconfig -p | grep -q libvulkan.so.1; then
    for deb in "$CARRY"/debs/*.deb; do dpkg -x "$deb" /; done
    ldconfig
  fi
  local icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
  if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then export VK_DRIVER_FILES=$icd; fi
  echo "vulkan loader: $(ldconfig -p | grep -m1 libvulkan.so.1 | awk '{print $NF}'); driver files: ${VK_DRIVER_FILES:-as the loader finds them}"
}

python_setup() {
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/pigoal-site "$CARRY"/wheels/*.whl
  export PYTHONPATH=/tmp/pigoal-site${PYTHONPATH:+:$PYTHONPATH}
}

run() {
  local steps=${1:-1500}
  local deadline=$((SECONDS + 530)) limit=90 work
  work=$(mktemp -d)
  python3 -c 'import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.argv[1]), open(sys.argv[2], "wb"))' \
    "$CARRY/pigoal.xz" "$work/pigoal"
  chmod +x "$work/pigoal"
  local pigoal=$work/pigoal
  vulkan_setup
  python_setup
  echo "gpu: $(nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null || echo none found)"
  echo "pigoal $("$pigoal" --version | cut -d' ' -f2-); torch $(python3 -c 'import torch; print(torch.__version__)');" \
    "$steps environment steps per seed, pigoal's defaults on both sides, no evaluations during the run"
  printf '%-26s %-8s %-11s %5s %8s %16s\n' benchmark method backend seeds seconds "seed-steps/s"
  local flags=(--steps "$steps" --eval-interval 1000000000 --eval-episodes 1 --checkpoint-interval 1000000000)
  for env in object-search object-manipulation; do
    "$pigoal" env export --env "$env" --preset small --out "$work/$env.npz" > /dev/null
    for method in dqn pi-goal; do
      for backend in "wgpu 1" "wgpu 10" "flex 1" "torch-cuda 1"; do
        read -r device seeds <<< "$backend"
        if [ $((deadline - SECONDS)) -lt "$limit" ]; then
          printf '%-26s %-8s %-11s %5s %8s %16s\n' "$env/small" "$method" "$device" "$seeds" - "skipped (time)"
          continue
        fi
        local command=("$pigoal" train --env "$env" --preset small --method "$method" --device "$device"
          --seeds "0..$seeds" "${flags[@]}" --out "$work/$env-$method-$device-$seeds")
        if [ "$device" = torch-cuda ]; then
          command=(python3 bench/reference/pigoal_reference.py --export "$work/$env.npz" --method "$method"
            --steps "$steps" --no-eval --log-interval 1000000000 --device cuda)
        fi
        local start status=0 seconds
        start=$(date +%s.%N)
        timeout "$limit" "${command[@]}" > "$work/log" 2>&1 || status=$?
        seconds=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN {printf "%.1f", b - a}')
        if [ "$status" -eq 0 ]; then
          printf '%-26s %-8s %-11s %5s %8s %16.1f\n' "$env/small" "$method" "$device" "$seeds" "$seconds" \
            "$(awk -v s="$seeds" -v n="$steps" -v t="$seconds" 'BEGIN {print s * n / t}')"
        else
          printf '%-26s %-8s %-11s %5s %8s %16s\n' "$env/small" "$method" "$device" "$seeds" "$seconds" "failed ($status)"
          tail -3 "$work/log" | sed 's/^/    /'
        fi
      done
    done
  done
  # Issue 47's item 4: the same seed on the same GPU and build, twice.
  if [ $((deadline - SECONDS)) -ge $((2 * limit)) ]; then
    for again in a b; do
      timeout "$limit" "$pigoal" train --env object-search --preset small --method pi-goal --device wgpu \
        --seed 0 "${flags[@]}" --out "$work/again-$again" > /dev/null 2>&1 || true
    done
    if [ -f "$work/again-a/metrics.csv" ] && cmp -s <(cut -d, -f1-7,9- "$work/again-a/metrics.csv") \
      <(cut -d, -f1-7,9- "$work/again-b/metrics.csv"); then
      echo "determinism: two wgpu runs of PI-Goal on object-search/small, seed 0: the same metrics (env steps/s aside)"
    else
      echo "determinism: two wgpu runs of PI-Goal on object-search/small, seed 0: the metrics differ:"
      diff <(cut -d, -f1-7,9- "$work/again-a/metrics.csv") <(cut -d, -f1-7,9- "$work/again-b/metrics.csv") | head -6
    fi
  else
    echo "determinism: skipped (time)"
  fi
  rm -rf "$work"
}

case ${1:-} in
  prepare) prepare ;;
  run) shift; run "$@" ;;
  *) echo "usage: bench/gpu.sh prepare | run [STEPS]" >&2; exit 2 ;;
esac
