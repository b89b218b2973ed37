#!/usr/bin/env bash
# The GPU path: L2M's data protocol and the full-width ensembles on one CUDA machine, within a
# time limit, in one command. Every step resumes where it stopped (rerun the same command).
#
#   MINUTES=60 tools/train_gpu.sh                 # 300 train houses × 100 windows, 10 val houses
#   HOUSES=2 WINDOWS=4 VAL_HOUSES=1 VAL_WINDOWS=4 MINUTES=0.2 WIDTH=4 DEVICE=cpu tools/train_gpu.sh
#                                                 # a smoke run on a CPU (minutes)
#   HOUSES=60 SEG_MINUTES=8 ENSEMBLES=0 tools/train_gpu.sh   # only a wider segmenter (8 min)
#
# Steps: houses (one process per core), map data (sharded over the cores, then merged), the
# L2M baseline ensemble and the thesis's best configuration (mapping=full_width: width 64,
# recipe=l2m unless RECIPE says otherwise), each given half of MINUTES, evaluated on the val
# windows (L2M's table-4.2 definition), then exported (float16, with their histories) to
# $OUT/weights/{l2m_baseline,l2m_best}. With SEG_MINUTES > 0, first the RGB segmenter
# (width SEG_WIDTH at SEG_INPUT², SEG_EPOCHS epochs of the cosine schedule, stopped at an
# epoch's end after SEG_MINUTES — choose SEG_EPOCHS to fit, or the learning rate is cut before
# it anneals; SEG_INIT=<segmenter.pt> starts from those weights; the agent runs the segmenter
# on a CPU at every step, so width and input size cost evaluation time too), scored
# against the shipped one on the val frames (tools/eval_segmenter.py) and exported to
# $OUT/weights/segmenter.pt; ENSEMBLES=0 skips the ensembles. Nothing else needs a GPU: the
# weights run on CPUs.
#
# Environment: PYTHON (python), OUT (outputs/gpu), MINUTES (60: training time for both
# ensembles together), HOUSES (300), WINDOWS (100 per house), VAL_HOUSES (10), VAL_WINDOWS
# (300), WIDTH (64), EPOCHS (40), RECIPE (l2m), SEGMENTATION (gt: the simulator's labels;
# learned needs SEGMENTER=<segmenter.pt>), JOBS (the number of cores), DEVICE (cuda),
# SEG_MINUTES (0: no segmenter), SEG_WIDTH (32), SEG_INPUT (64), SEG_EPOCHS (10), SEG_INIT
# (none), ENSEMBLES (1).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
OUT=${OUT:-outputs/gpu}
MINUTES=${MINUTES:-60}
HOUSES=${HOUSES:-300}
WINDOWS=${WINDOWS:-100}
VAL_HOUSES=${VAL_HOUSES:-10}
VAL_WINDOWS=${VAL_WINDOWS:-300}
WIDTH=${WIDTH:-64}
EPOCHS=${EPOCHS:-40}
RECIPE=${RECIPE:-l2m}
SEGMENTATION=${SEGMENTATION:-gt}
SEGMENTER=${SEGMENTER:-weights/segmenter.pt}
JOBS=${JOBS:-$(nproc)}
DEVICE=${DEVICE:-cuda}
SEG_MINUTES=${SEG_MINUTES:-0}
SEG_WIDTH=${SEG_WIDTH:-32}
SEG_INPUT=${SEG_INPUT:-64}
SEG_EPOCHS=${SEG_EPOCHS:-10}
SEG_INIT=${SEG_INIT:-}
ENSEMBLES=${ENSEMBLES:-1}
export MUJOCO_GL=${MUJOCO_GL:-egl} PYTHONUNBUFFERED=1
mkdir -p "$OUT"
log() { echo "[train_gpu $(date +%H:%M:%S)] $*" | tee -a "$OUT/log.txt"; }

if [ "$DEVICE" = cuda ]; then
  "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 'no CUDA device: set DEVICE=cpu for a smoke run')"
fi

shards() {  # run "$@ shard=k num_shards=JOBS" for every k at once, then wait for all
  local pids=() k
  for ((k = 0; k < JOBS; k++)); do
    "$@" shard=$k num_shards=$JOBS progress=false >>"$OUT/log.txt" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p"; done
}

log "houses: $HOUSES train, $VAL_HOUSES val ($JOBS processes)"
shards "$PY" tools/generate_houses.py split=train num_houses=$HOUSES
shards "$PY" tools/generate_houses.py split=val num_houses=$VAL_HOUSES

log "map data: $WINDOWS windows per train house, $VAL_WINDOWS per val house"
COLLECT="rgb=true"
shards "$PY" tools/collect_map_data.py split=train num_houses=$HOUSES windows_per_house=$WINDOWS seed=0 $COLLECT output="$OUT/data/train.h5"
"$PY" tools/collect_map_data.py split=train num_houses=$HOUSES windows_per_house=$WINDOWS seed=0 $COLLECT output="$OUT/data/train.h5" progress=false
shards "$PY" tools/collect_map_data.py split=val num_houses=$VAL_HOUSES windows_per_house=$VAL_WINDOWS seed=1 $COLLECT output="$OUT/data/val.h5"
"$PY" tools/collect_map_data.py split=val num_houses=$VAL_HOUSES windows_per_house=$VAL_WINDOWS seed=1 $COLLECT output="$OUT/data/val.h5" progress=false

if [ "$SEG_MINUTES" != 0 ]; then
  log "segmenter: width $SEG_WIDTH at ${SEG_INPUT}², $SEG_EPOCHS epochs, at most $SEG_MINUTES min"
  "$PY" tools/train_segmenter.py data="$OUT/data/train.h5" val_data="$OUT/data/val.h5" val_frames=3000 \
    model.width=$SEG_WIDTH input_size=$SEG_INPUT epochs=$SEG_EPOCHS batch_size=64 lr=1e-3 \
    ${SEG_INIT:+init=$SEG_INIT} device=$DEVICE max_minutes=$SEG_MINUTES progress=false \
    output="$OUT/segmenter" | tee -a "$OUT/log.txt"
  "$PY" tools/export_weights.py source="$OUT/segmenter/segmenter.pt" output="$OUT/weights/segmenter.pt" | tee -a "$OUT/log.txt"
  "$PY" tools/eval_segmenter.py data="$OUT/data/val.h5" "+segmenters={trained: $OUT/weights/segmenter.pt}" \
    output="$OUT/segmenter_eval/eval.json" >>"$OUT/log.txt"
fi
if [ "$ENSEMBLES" = 0 ]; then
  log "done: $OUT/weights/segmenter.pt (ENSEMBLES=0: no ensembles)"
  exit 0
fi

log "input caches ($JOBS processes sharing the pieces)"
CACHE="data=$OUT/data/train.h5 val_data=$OUT/data/val.h5 segmentation=$SEGMENTATION segmenter=$SEGMENTER num_threads=1 cache_only=true progress=false"
pids=()
for ((k = 0; k < JOBS; k++)); do
  OMP_NUM_THREADS=1 "$PY" tools/train_mapper.py $CACHE >>"$OUT/log.txt" 2>&1 &
  pids+=($!)
done
for p in "${pids[@]}"; do wait "$p"; done

HALF=$("$PY" -c "print($MINUTES / 2)")
COMMON="data=$OUT/data/train.h5 val_data=$OUT/data/val.h5 mapping=full_width model.width=$WIDTH recipe=$RECIPE epochs=$EPOCHS device=$DEVICE max_minutes=$HALF loader_workers=4 segmentation=$SEGMENTATION segmenter=$SEGMENTER progress=false"
log "baseline ensemble ($HALF min)"
"$PY" tools/train_mapper.py $COMMON output="$OUT/mapper/baseline" | tee -a "$OUT/log.txt"
log "best configuration ($HALF min)"
"$PY" tools/train_mapper.py +experiment=best $COMMON output="$OUT/mapper/best" | tee -a "$OUT/log.txt"

for name in baseline best; do
  log "evaluate and export $name"
  "$PY" tools/eval_mapper.py checkpoints="$OUT/mapper/$name" data="$OUT/data/val.h5" segmentation=$SEGMENTATION segmenter=$SEGMENTER | tee -a "$OUT/log.txt"
  "$PY" tools/export_weights.py source="$OUT/mapper/$name" output="$OUT/weights/l2m_$name" | tee -a "$OUT/log.txt"
done
log "done: $OUT/weights (copy to weights/ to ship), histories in $OUT/mapper/*/metrics.jsonl"
