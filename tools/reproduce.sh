#!/usr/bin/env bash
# The thesis's tables 4.2 and 4.3 and figures 4.2-4.6 in one command, from a fresh clone
# (issue 19). Every step resumes where it stopped: rerun the same command after an
# interruption, and finished work is kept.
#
#   tools/reproduce.sh                        # the shipped weights: table 4.2 on 3,000 val windows,
#                                             # table 4.3's default rows x 680 episodes x 2 stop modes, report
#   EXTRAS=1 tools/reproduce.sh               # also the extra rows (30k-window ensembles, σ alone,
#                                             # the fine-tuned segmenter)
#   EPISODES=main tools/reproduce.sh          # 20 episodes per row (the main job's selection), for a try
#   STAGES="maps report" tools/reproduce.sh   # only some stages (data train sweeps maps nav report)
#   TRAIN=1 tools/reproduce.sh                # first re-collect the data and retrain the segmenter and
#                                             # both ensembles (weights/README.md's commands; hours)
#   SWEEPS=1 tools/reproduce.sh               # also the sweeps of figures 4.2-4.4 (3 seeds each)
#   SHARD=0 NUM_SHARDS=4 STAGES=nav tools/reproduce.sh   # one machine's share of the navigation
#                                             # runs; then STAGES=report on the merged folder
#   ROWS="oracle frontier" STAGES=nav tools/reproduce.sh   # only these rows of table 4.3
#   DRY=1 tools/reproduce.sh                  # print the commands, run nothing
#
# Stages: data (val houses' map windows for table 4.2; with TRAIN=1 also the train houses and
# windows), train (TRAIN=1: segmenter, L2M baseline and best ensembles into $OUT/weights),
# sweeps (SWEEPS=1), maps (tools/eval_mapper.py per ensemble, L2M's definition beside mjnav's),
# nav (tools/evaluate.py per row of table 4.3, the same episodes for every row), report
# (shards merged, figures, tools/make_report.py -> $REPORT).
#
# Environment: PYTHON (python), OUT (outputs/reproduce), STAGES, TRAIN (0), SWEEPS (0), EPISODES
# (full: all 680 | main: the main job's 20 | a number: that many per target combination),
# MAP_SEGMENTATION (gt: the labels the shipped ensembles were trained on; learned: the
# segmenter's), SHARD / NUM_SHARDS (0 / 1), ROWS (names of table 4.3's rows to run; empty: the
# default rows, and with EXTRAS=1 the extra rows too), EXTRAS (0),
# REPORT (docs/results.md), DRY (0).
# Wall time on this project's 2-core CPU: README "Reproducing the thesis".
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
OUT=${OUT:-outputs/reproduce}
TRAIN=${TRAIN:-0}
SWEEPS=${SWEEPS:-0}
EPISODES=${EPISODES:-full}
MAP_SEGMENTATION=${MAP_SEGMENTATION:-gt}
SHARD=${SHARD:-0}
NUM_SHARDS=${NUM_SHARDS:-1}
REPORT=${REPORT:-docs/results.md}
DRY=${DRY:-0}
EXTRAS=${EXTRAS:-0}
ONLY_ROWS=${ROWS:-}  # (the environment's ROWS: names; TABLE_ROWS below holds the rows)
DEFAULT_STAGES="data"
[ "$TRAIN" = 1 ] && DEFAULT_STAGES="$DEFAULT_STAGES train"
[ "$SWEEPS" = 1 ] && DEFAULT_STAGES="$DEFAULT_STAGES sweeps"
STAGES=${STAGES:-"$DEFAULT_STAGES maps nav report"}
export MUJOCO_GL=${MUJOCO_GL:-egl} PYTHONUNBUFFERED=1

case "$EPISODES" in
  full) SELECT="per_combination=0 num_episodes=0" ;;
  main) SELECT="" ;;
  *[!0-9]* | "") echo "EPISODES=$EPISODES: use full, main or a number of episodes per target combination" >&2; exit 2 ;;
  *) SELECT="per_combination=$EPISODES num_episodes=0" ;;
esac
for s in $STAGES; do
  case "$s" in data | train | sweeps | maps | nav | report) ;;
    *) echo "STAGES: unknown stage '$s' (use data train sweeps maps nav report)" >&2; exit 2 ;;
  esac
done

[ "$DRY" = 1 ] || mkdir -p "$OUT"
log() { [ "$DRY" = 1 ] || echo "[reproduce $(date +%H:%M:%S)] $*" | tee -a "$OUT/log.txt"; }
run() {  # run (or, DRY=1, print) one command line; its output goes to the log too
  if [ "$DRY" = 1 ]; then
    printf '%q ' "$@"
    echo
  else
    local line="${*//"$PWD/"/}"  # (the records name paths relative to the repository)
    log "$line"
    local t0=$SECONDS
    "$@" 2>&1 | tee -a "$OUT/log.txt"
    # each command's wall time (seconds, tab, command)
    printf '%s\t%s\n' "$((SECONDS - t0))" "$line" >>"$OUT/times.tsv"
  fi
}
has() { [[ " $STAGES " == *" $1 "* ]]; }
fresh() {  # fresh OUT INPUT...: OUT exists and is newer than every INPUT (a rerun keeps it)
  local out=$1
  shift
  [ "$DRY" != 1 ] && [ -e "$out" ] || return 1
  for f in "$@"; do [ "$out" -nt "$f" ] || return 1; done
}

DATA=$OUT/map_data
VAL=$DATA/val_paths.h5
# the same val windows with the path's steps before each stored (history=true): L2M's inputs,
# which count every view since the path's start (docs/mapping.md)
VALH=$DATA/val_paths_history.h5
if [ "$TRAIN" = 1 ]; then W=$OUT/weights; else W=weights; fi
BASELINE=$W/l2m_baseline_paths
BEST=$W/l2m_best_paths
B30K=$W/l2m_baseline_30k  # the baseline continued on all 30,000 training windows
B30KS=$W/l2m_baseline_30k_skip  # … with the observed skip's gains trained on top (an ablation)
BEST30K=$W/l2m_best_30k  # the best configuration continued on the same 30,000 windows
B30KM=$W/l2m_baseline_30k_more  # the 30k baseline, 650 more steps per member, lr annealed to 0
BEST30KM=$W/l2m_best_30k_more  # the best configuration's 30k ensemble annealed the same way
BHIST=$W/l2m_baseline_history  # the annealed baseline, 650 more steps on L2M's inputs (history)
# the shipped ensembles the maps stage evaluates (table 4.2), in the report's order: name|weights
ENSEMBLES=("baseline|$BASELINE" "best|$BEST" "baseline_30k|$B30K" "baseline_30k_skip|$B30KS" "best_30k|$BEST30K" "baseline_30k_more|$B30KM" "best_30k_more|$BEST30KM")
# … and those the maps stage also evaluates with L2M's inputs ($VALH, the simulator's labels)
HISTORY_ENSEMBLES=("baseline_30k_more|$B30KM" "best_30k_more|$BEST30KM" "baseline_history|$BHIST")
SEGMENTER=$W/segmenter_paths.pt
SEGMENTER_MORE=$W/segmenter_paths_more.pt  # the same segmenter, 5 more epochs (lr annealed to 0)

if has data; then
  run "$PY" tools/collect_map_data.py split=val num_houses=10 windows_per_house=300 rgb=true seed=1 progress=false output="$VAL"
  run "$PY" tools/collect_map_data.py split=val num_houses=10 windows_per_house=300 history=true seed=1 progress=false output="$VALH"
  if [ "$TRAIN" = 1 ]; then
    run "$PY" tools/generate_houses.py split=train num_houses=300
    run "$PY" tools/collect_map_data.py split=train num_houses=300 windows_per_house=100 rgb=true seed=0 progress=false output="$DATA/train_paths.h5"
    run "$PY" tools/subset_map_data.py source="$DATA/train_paths.h5" windows=12000 seed=0 output="$DATA/train_paths_12k.h5"
    run "$PY" tools/subset_map_data.py source="$DATA/val_paths.h5" windows=300 seed=0 output="$DATA/val_paths_300.h5"
    # 12k training windows with their paths' earlier steps (L2M's inputs), and 300 of $VALH
    run "$PY" tools/collect_map_data.py split=train num_houses=300 windows_per_house=40 history=true seed=0 progress=false output="$DATA/train_paths_history_12k.h5"
    run "$PY" tools/subset_map_data.py source="$VALH" windows=300 seed=0 output="$DATA/val_paths_history_300.h5"
  fi
fi

if has train; then
  [ "$TRAIN" = 1 ] || { echo "STAGES=train needs TRAIN=1 (it writes \$OUT/weights)" >&2; exit 2; }
  run "$PY" tools/train_segmenter.py data="$DATA/train_paths.h5" val_data="$VAL" val_frames=3000 model.width=16 input_size=64 epochs=2 num_threads=1 progress=false output="$OUT/segmenter_paths"
  run "$PY" tools/export_weights.py source="$OUT/segmenter_paths/segmenter.pt" output="$SEGMENTER"
  run "$PY" tools/train_segmenter.py data="$DATA/train_paths.h5" val_data="$VAL" val_frames=3000 model.width=16 input_size=64 init="$SEGMENTER" epochs=5 lr=4e-4 warmup_steps=50 num_threads=1 progress=false output="$OUT/segmenter_paths_more"
  run "$PY" tools/export_weights.py source="$OUT/segmenter_paths_more/segmenter.pt" output="$SEGMENTER_MORE"
  # train_ensemble NAME WEIGHTS ARGS...: the input cache, then two processes of two members
  # each (one per core), the evaluation on the val windows, the export to WEIGHTS
  train_ensemble() {
    local name=$1 dest=$2
    shift 2
    run "$PY" tools/train_mapper.py "$@" cache_only=true
    if [ "$DRY" = 1 ]; then
      run "$PY" tools/train_mapper.py "$@" members=[0,1] output="$OUT/mapper/$name"
      run "$PY" tools/train_mapper.py "$@" members=[2,3] output="$OUT/mapper/$name"
    else
      run "$PY" tools/train_mapper.py "$@" members=[0,1] output="$OUT/mapper/$name" &
      local a=$!
      run "$PY" tools/train_mapper.py "$@" members=[2,3] output="$OUT/mapper/$name"
      wait "$a"
    fi
    # (EVAL_DATA=…: evaluate on another val file, e.g. $VALH for an ensemble of L2M's inputs)
    run "$PY" tools/eval_mapper.py checkpoints="$OUT/mapper/$name" data="${EVAL_DATA:-$VAL}" segmentation=gt output="$OUT/mapper_eval/train_$name.json"
    run "$PY" tools/export_weights.py source="$OUT/mapper/$name" output="$dest" eval="$OUT/mapper_eval/train_$name.json"
  }
  C="data=$DATA/train_paths_12k.h5 val_data=$DATA/val_paths_300.h5 segmentation=gt recipe=cpu epochs=3 max_batches_per_epoch=290 num_threads=1 progress=false"
  # shellcheck disable=SC2086
  train_ensemble baseline "$BASELINE" $C
  # shellcheck disable=SC2086
  train_ensemble best "$BEST" +experiment=best $C
  # the baseline continued on all 30k windows (weights/README.md; the shipped run was cut by
  # a time limit at 713-929 steps per member, this one runs its 1,400 in full)
  C30K="data=$DATA/train_paths.h5 val_data=$DATA/val_paths_300.h5 segmentation=gt recipe=cpu num_threads=1 progress=false"
  # shellcheck disable=SC2086
  train_ensemble baseline_30k "$B30K" $C30K init="$BASELINE" epochs=2 max_batches_per_epoch=700
  # the observed skip's 30 gains per member on top of the frozen 30k baseline (docs/mapping.md)
  # shellcheck disable=SC2086
  train_ensemble baseline_30k_skip "$B30KS" $C30K init="$B30K" model.observed_skip=true 'trainable=[occupancy_gain,semantic_gain]' lr=5e-3 warmup_steps=20 epochs=1 max_batches_per_epoch=300
  # the best configuration on the same windows and schedule, from the best 12k ensemble (the
  # shipped one: each member capped at the 30k baseline's total steps, weights/README.md)
  # shellcheck disable=SC2086
  train_ensemble best_30k "$BEST30K" $C30K +experiment=best init="$BEST" epochs=2 max_batches_per_epoch=700
  # the shipped 30k baseline's run ended with its lr still at 3-5e-4 (the time limit): 650 more
  # steps per member on the same windows, a cosine from 5e-4 to 0 (weights/README.md); after a
  # retrained 30k run, which ends its schedule, this is a warm restart instead
  # shellcheck disable=SC2086
  train_ensemble baseline_30k_more "$B30KM" $C30K init="$B30K" epochs=1 max_batches_per_epoch=650 lr=5e-4 warmup_steps=15
  # the best configuration's 30k members annealed the same way (equal steps to the baseline's)
  # shellcheck disable=SC2086
  train_ensemble best_30k_more "$BEST30KM" $C30K +experiment=best init="$BEST30K" epochs=1 max_batches_per_epoch=650 lr=5e-4 warmup_steps=15
  # the annealed baseline, 650 more steps per member on 12k windows with L2M's inputs (every
  # view since the path's start), evaluated with them (docs/mapping.md)
  CH="data=$DATA/train_paths_history_12k.h5 val_data=$DATA/val_paths_history_300.h5 segmentation=gt recipe=cpu num_threads=1 progress=false"
  # shellcheck disable=SC2086
  EVAL_DATA=$VALH train_ensemble baseline_history "$BHIST" $CH init="$B30KM" epochs=1 max_batches_per_epoch=650 lr=5e-4 warmup_steps=15
fi

if has sweeps; then
  [ -e "$DATA/train_paths.h5" ] || [ "$DRY" = 1 ] || { echo "the sweeps need $DATA/train_paths.h5: run with TRAIN=1 first" >&2; exit 2; }
  run "$PY" tools/subset_map_data.py source="$DATA/train_paths.h5" windows=3000 seed=1 output="$DATA/train_paths_3k.h5"
  S="data=$DATA/train_paths_3k.h5 val_data=$DATA/val_paths_300.h5 segmentation=gt recipe=cpu warmup_steps=10 progress=false"
  for kind in loss_weights losses lstm; do
    # shellcheck disable=SC2086
    run "$PY" tools/train_mapper.py -m +sweep=$kind $S epochs=1 max_batches_per_epoch=80 hydra.sweep.dir="$OUT/sweeps/$kind"
  done
  # capacity (issue 17): width 4 / 8 / 16 at 200 steps each (80 say little about capacity)
  # shellcheck disable=SC2086
  run "$PY" tools/train_mapper.py -m +sweep=width $S epochs=2 max_batches_per_epoch=100 hydra.sweep.dir="$OUT/sweeps/width"
fi

if has maps; then
  LABELS=()  # what the inputs' labels come from: the segmenter's weights, when they are its
  [ "$MAP_SEGMENTATION" = learned ] && LABELS=("$SEGMENTER")
  for ensemble in "${ENSEMBLES[@]}"; do
    name=${ensemble%%|*} ck=${ensemble#*|}
    ev=$OUT/mapper_eval/l2m_$name/eval.json
    if fresh "$ev" "$ck"/member*.pt "$VAL" "${LABELS[@]}" \
      && grep -q "\"segmentation\": \"$MAP_SEGMENTATION\"" "$ev"; then
      log "kept $ev (made with segmentation=$MAP_SEGMENTATION, newer than its inputs)"
      continue
    fi
    run "$PY" tools/eval_mapper.py checkpoints="$ck" data="$VAL" segmentation=$MAP_SEGMENTATION segmenter="$SEGMENTER" output="$ev"
  done
  # the segmenters' per-class IoU on the same val frames, paired (the report's Segmentation)
  ev=$OUT/segmenter_eval/eval.json
  if fresh "$ev" "$SEGMENTER" "$SEGMENTER_MORE" "$VAL"; then
    log "kept $ev (newer than its inputs)"
  else
    run "$PY" tools/eval_segmenter.py data="$VAL" "+segmenters={segmenter_paths_more: $SEGMENTER_MORE}" segmenters.segmenter_paths="$SEGMENTER" output="$ev"
  fi
  for ensemble in "${HISTORY_ENSEMBLES[@]}"; do  # (no RGB stored: always the simulator's labels)
    name=${ensemble%%|*} ck=${ensemble#*|}
    ev=$OUT/mapper_eval/l2m_$name/eval_history.json
    if fresh "$ev" "$ck"/member*.pt "$VALH"; then
      log "kept $ev (newer than its inputs)"
      continue
    fi
    run "$PY" tools/eval_mapper.py checkpoints="$ck" data="$VALH" segmentation=gt output="$ev"
  done
fi

# table 4.3's rows: folder under $OUT/eval, then the evaluation's settings (the same episodes)
DEFAULT_ROWS=(
  "l2m_baseline|checkpoints=$BASELINE segmenter=$SEGMENTER"
  "l2m_best|checkpoints=$BEST segmenter=$SEGMENTER"
  "l2m_baseline_gt|checkpoints=$BASELINE segmentation=gt"
  "l2m_baseline_thesis_policy|checkpoints=$BASELINE segmenter=$SEGMENTER agent.goals.legs=euclidean agent.stop.rule=thesis"
  "frontier|method=frontier segmenter=$SEGMENTER"
  "oracle|method=oracle"
  # what the prediction is worth: the best mapper under L2M's inputs, a perfect predictor (the
  # ground truth's crop in the ensemble's place), and UCB's σ ablated (the mean alone)
  "l2m_baseline_history|checkpoints=$BHIST segmenter=$SEGMENTER"
  "l2m_perfect|method=l2m_perfect segmenter=$SEGMENTER"
  "l2m_baseline_history_mean|checkpoints=$BHIST segmenter=$SEGMENTER agent.goals.alpha1=0"
)
EXTRA_ROWS=(  # EXTRAS=1, or named in ROWS: the ensembles continued on the 30k windows
  "l2m_baseline_30k|checkpoints=$B30K segmenter=$SEGMENTER"
  "l2m_baseline_30k_skip|checkpoints=$B30KS segmenter=$SEGMENTER"
  "l2m_best_30k|checkpoints=$BEST30K segmenter=$SEGMENTER"
  # goals scored by σ alone (the other side of the uncertainty ablation)
  "l2m_baseline_history_sigma|checkpoints=$BHIST segmenter=$SEGMENTER agent.goals.objective=sigma"
  # the fine-tuned segmenter (and its own stop calibration): the best mapper, and frontier
  # exploration run again with it (rows compared must share segmenter and stop)
  "l2m_baseline_history_segmore|checkpoints=$BHIST segmenter=$SEGMENTER_MORE"
  "frontier_segmore|method=frontier segmenter=$SEGMENTER_MORE"
  # the perfect predictor with it; and its labels left void below 90 % confidence (their own
  # stop calibration, weights/segmenter_paths_more.conf0.9.stop.json)
  "l2m_perfect_segmore|method=l2m_perfect segmenter=$SEGMENTER_MORE"
  "l2m_baseline_history_segmore_conf0.9|checkpoints=$BHIST segmenter=$SEGMENTER_MORE segmenter_min_confidence=0.9"
  # the same labels, the stop at that calibration's highest window recall with precision >= 0.9
  "l2m_baseline_history_segmore_conf0.9_p90|checkpoints=$BHIST segmenter=$SEGMENTER_MORE segmenter_min_confidence=0.9 agent.stop.min_points=100 agent.stop.min_share=0.05"
  # all of its labels, the stop calibrated on whole logged episodes (tools/calibrate_stop_episodes.py;
  # weights/README.md): chosen by the replay's lower bound, and by the midpoint of its bounds
  "l2m_baseline_history_segmore_episodes|checkpoints=$BHIST segmenter=$SEGMENTER_MORE stop_calibration=weights/segmenter_paths_more.episodes.stop.json"
  "l2m_baseline_history_segmore_episodes_mean|checkpoints=$BHIST segmenter=$SEGMENTER_MORE stop_calibration=weights/segmenter_paths_more.episodes_mean.stop.json"
  # frontier exploration under that stop (rows compared must share segmenter and stop)
  "frontier_segmore_episodes_mean|method=frontier segmenter=$SEGMENTER_MORE stop_calibration=weights/segmenter_paths_more.episodes_mean.stop.json"
  # and under the rule the same replay chose on a log of its own (the μ a rule thresholds is the
  # map source's: docs/policy.md)
  "frontier_segmore_episodes_frontier|method=frontier segmenter=$SEGMENTER_MORE stop_calibration=weights/segmenter_paths_more.frontier_episodes_mean.stop.json"
)
TABLE_ROWS=("${DEFAULT_ROWS[@]}" "${EXTRA_ROWS[@]}")
NAMES=" ${TABLE_ROWS[*]%%|*} "
for name in $ONLY_ROWS; do  # ROWS="oracle frontier": only those rows' navigation
  [[ "$NAMES" == *" $name "* ]] || { echo "ROWS: unknown row '$name' (use:$NAMES)" >&2; exit 2; }
done
# the rows the nav stage runs: those named in ROWS, else the default ones (and the extras)
if [ -n "$ONLY_ROWS" ]; then
  RUN_NAMES=" $ONLY_ROWS "
elif [ "$EXTRAS" = 1 ]; then
  RUN_NAMES=$NAMES
else
  RUN_NAMES=" ${DEFAULT_ROWS[*]%%|*} "
fi
SHARDING=""
[ "$NUM_SHARDS" -gt 1 ] && SHARDING="shard=$SHARD num_shards=$NUM_SHARDS"
if has nav; then
  for row in "${TABLE_ROWS[@]}"; do
    name=${row%%|*}
    [[ "$RUN_NAMES" == *" $name "* ]] || continue
    # shellcheck disable=SC2086
    run "$PY" tools/evaluate.py ${row#*|} $SELECT $SHARDING videos=0 progress=false output="$OUT/eval/$name"
  done
fi

if has report; then
  for row in "${TABLE_ROWS[@]}"; do
    name=${row%%|*}
    if [ "$DRY" = 1 ] || ls -d "$OUT/eval/$name"/shard* >/dev/null 2>&1; then
      # shellcheck disable=SC2086
      run "$PY" tools/evaluate.py ${row#*|} $SELECT report_only=true output="$OUT/eval/$name"
    fi
  done
  if [ "$SWEEPS" = 1 ]; then
    for kind in loss_weights losses lstm width; do
      run "$PY" tools/plot_sweep.py sweep_dir="$OUT/sweeps/$kind" kind=$kind
      for ext in png json; do  # (docs/figures/<kind>_paths.*: the goal-path data's figures)
        run cp "$OUT/sweeps/$kind/$kind.$ext" "docs/figures/${kind}_paths.$ext"
      done
    done
  fi
  run "$PY" tools/make_report.py runs="$OUT" output="$REPORT"
fi
log "done"
