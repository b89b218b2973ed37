# tools/make_report.py: docs/results.md from the runs' output files (see README "Reproducing").
defaults:
  - make_report_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

# where the runs are: tools/reproduce.sh writes them below its OUT (runs=$OUT)
runs: outputs/reproduce
# eval.json of each shipped ensemble (tools/eval_mapper.py; reproduce.sh's maps stage)
mappers:
  L2M baseline: ${runs}/mapper_eval/l2m_baseline/eval.json
  focal + λ + LSTM: ${runs}/mapper_eval/l2m_best/eval.json
  L2M baseline, 30k windows: ${runs}/mapper_eval/l2m_baseline_30k/eval.json
  L2M baseline, 30k windows + observed skip (ablation): ${runs}/mapper_eval/l2m_baseline_30k_skip/eval.json
  focal + λ + LSTM, 30k windows: ${runs}/mapper_eval/l2m_best_30k/eval.json
  L2M baseline, 30k windows + 650 steps (lr annealed): ${runs}/mapper_eval/l2m_baseline_30k_more/eval.json
  focal + λ + LSTM, 30k windows + 650 steps (lr annealed): ${runs}/mapper_eval/l2m_best_30k_more/eval.json
  # the same val windows with L2M's inputs: every view since the path's start (history=true)
  L2M baseline, 30k + 650 steps, L2M's inputs (views since the path's start): ${runs}/mapper_eval/l2m_baseline_30k_more/eval_history.json
  focal + λ + LSTM, 30k + 650 steps, L2M's inputs: ${runs}/mapper_eval/l2m_best_30k_more/eval_history.json
  L2M baseline trained on L2M's inputs (650 more steps, 12k windows), L2M's inputs: ${runs}/mapper_eval/l2m_baseline_history/eval_history.json
# more (best configuration → its baseline) pairs on the same data and steps
mapper_pairs:
  focal + λ + LSTM, 30k windows: L2M baseline, 30k windows
  focal + λ + LSTM, 30k windows + 650 steps (lr annealed): L2M baseline, 30k windows + 650 steps (lr annealed)
  "focal + λ + LSTM, 30k + 650 steps, L2M's inputs": "L2M baseline, 30k + 650 steps, L2M's inputs (views since the path's start)"
# table 4.3's rows (reproduce.sh's nav stage); the first is the thesis's Multi-obj-L2M
# counterpart (L2M's model: the CE/CE baseline)
navigation:
  L2M baseline, learned seg.: ${runs}/eval/l2m_baseline
  focal + λ + LSTM, learned seg.: ${runs}/eval/l2m_best
  L2M baseline, simulator labels: ${runs}/eval/l2m_baseline_gt
  L2M baseline, the thesis's policy (Euclidean legs, μ stop): ${runs}/eval/l2m_baseline_thesis_policy
  frontier exploration (no prediction): ${runs}/eval/frontier
  oracle map: ${runs}/eval/oracle
  # the best mapper with the inputs the online mapper feeds (every view since the start), the
  # perfect predictor (the ground truth's crop in the ensemble's place), and the ablation of σ
  "L2M baseline on L2M's inputs, learned seg.": ${runs}/eval/l2m_baseline_history
  "L2M, perfect prediction, learned seg.": ${runs}/eval/l2m_perfect
  "L2M baseline on L2M's inputs, mean alone (α1 = 0)": ${runs}/eval/l2m_baseline_history_mean
main_navigation: L2M baseline, learned seg.
thesis_policy_navigation: L2M baseline, the thesis's policy (Euclidean legs, μ stop)
# the stop finding read for these rows too: with exact labels, is the own stop still the bottleneck?
stop_navigation:
  - L2M baseline, simulator labels
# the extra rows (tools/reproduce.sh runs them with EXTRAS=1): absent, they are listed as not run
extra_navigation:
  L2M baseline continued on 30k windows, learned seg.: ${runs}/eval/l2m_baseline_30k
  L2M baseline on 30k windows + observed skip (ablation), learned seg.: ${runs}/eval/l2m_baseline_30k_skip
  focal + λ + LSTM on 30k windows, learned seg.: ${runs}/eval/l2m_best_30k
  "L2M baseline on L2M's inputs, σ alone": ${runs}/eval/l2m_baseline_history_sigma
  # the fine-tuned segmenter (weights/segmenter_paths_more.pt) with its own stop calibration
  "L2M baseline on L2M's inputs, fine-tuned seg.": ${runs}/eval/l2m_baseline_history_segmore
  "frontier exploration, fine-tuned seg.": ${runs}/eval/frontier_segmore
  "L2M, perfect prediction, fine-tuned seg.": ${runs}/eval/l2m_perfect_segmore
  # its labels void below 90 % softmax confidence, with the stop calibrated for them
  "L2M baseline on L2M's inputs, fine-tuned seg. ≥ 90 % confident": ${runs}/eval/l2m_baseline_history_segmore_conf0.9
  # the same labels, a looser stop: 100 points / share 0.05 (window precision ≥ 0.9)
  "L2M baseline on L2M's inputs, fine-tuned seg. ≥ 90 % confident, looser stop": ${runs}/eval/l2m_baseline_history_segmore_conf0.9_p90
  # all of its labels, the stop calibrated on whole episodes: chosen by the replay's lower bound
  # (weights/segmenter_paths_more.episodes.stop.json), and by the midpoint of its bounds (…episodes_mean…)
  "L2M baseline on L2M's inputs, fine-tuned seg., stop calibrated on episodes": ${runs}/eval/l2m_baseline_history_segmore_episodes
  "L2M baseline on L2M's inputs, fine-tuned seg., stop calibrated on episodes (bounds' midpoint)": ${runs}/eval/l2m_baseline_history_segmore_episodes_mean
  "frontier exploration, fine-tuned seg., stop calibrated on episodes (bounds' midpoint)": ${runs}/eval/frontier_segmore_episodes_mean
  "frontier exploration, fine-tuned seg., stop calibrated on its own episodes": ${runs}/eval/frontier_segmore_episodes_frontier
# what the prediction is worth: no prediction → the best learned → a perfect predictor → the true map
worth_ladder:
  - frontier exploration (no prediction)
  - "L2M baseline on L2M's inputs, learned seg."
  - "L2M, perfect prediction, learned seg."
  - oracle map
# does σ help goal selection? UCB (α1 = 0.1) first, then the mean alone and σ alone
uncertainty_ablation:
  - "L2M baseline on L2M's inputs, learned seg."
  - "L2M baseline on L2M's inputs, mean alone (α1 = 0)"
  - "L2M baseline on L2M's inputs, σ alone"
# the segmenters' per-class IoU on the same val frames (tools/eval_segmenter.py; reproduce.sh's maps stage)
segmenter_eval: ${runs}/segmenter_eval/eval.json
# more paired tables of navigation rows ([a, b] → a − b), each under its lead
pair_tables:
  - lead: "**What the segmenter changes.** Rows that differ in the segmenter and its stop calibration alone"
    pairs:
      - ["L2M baseline on L2M's inputs, fine-tuned seg.", "L2M baseline on L2M's inputs, learned seg."]
      - ["frontier exploration, fine-tuned seg.", "frontier exploration (no prediction)"]
  - lead: "**Does prediction pay with the fine-tuned segmenter?** Methods that share it and its stop calibration"
    pairs:
      - ["L2M baseline on L2M's inputs, fine-tuned seg.", "frontier exploration, fine-tuned seg."]
      - ["L2M, perfect prediction, fine-tuned seg.", "frontier exploration, fine-tuned seg."]
  - lead: "**Confident labels only.** The fine-tuned segmenter's pixels below 90 % softmax confidence left void, the stop calibrated for them (the highest window recall at precision ≥ 0.95: 100 points / share 0.2; the looser stop at ≥ 0.9: 100 / 0.05), against all of its labels (800 / 0.3)"
    pairs:
      - ["L2M baseline on L2M's inputs, fine-tuned seg. ≥ 90 % confident", "L2M baseline on L2M's inputs, fine-tuned seg."]
      - ["L2M baseline on L2M's inputs, fine-tuned seg. ≥ 90 % confident, looser stop", "L2M baseline on L2M's inputs, fine-tuned seg."]
  - lead: "**The stop calibrated on episodes.** The same labels and maps; the own stop's rule chosen by replaying rules along logged oracle-stop episodes of other starts (seed 1; tools/calibrate_stop_episodes.py), against the rule chosen on map windows: chosen by the replay's lower bound (a visit left unstopped fails), and by the midpoint of its lower and upper bounds"
    pairs:
      - ["L2M baseline on L2M's inputs, fine-tuned seg., stop calibrated on episodes", "L2M baseline on L2M's inputs, fine-tuned seg."]
      - ["L2M baseline on L2M's inputs, fine-tuned seg., stop calibrated on episodes (bounds' midpoint)", "L2M baseline on L2M's inputs, fine-tuned seg."]
  - lead: "**Does prediction pay with the stop calibrated on episodes?** L2M and frontier exploration with the fine-tuned segmenter and the episode calibration's midpoint rule (its oracle-stop half is the window-calibrated rows': the own stop does not act there)"
    pairs:
      - ["L2M baseline on L2M's inputs, fine-tuned seg., stop calibrated on episodes (bounds' midpoint)", "frontier exploration, fine-tuned seg., stop calibrated on episodes (bounds' midpoint)"]
  - lead: "**Each method with the stop calibrated on its own episodes.** The same replay and objective (the midpoint) on a log of each method's own oracle-stop episodes (seed 1): L2M's rule weights/segmenter_paths_more.episodes_mean.stop.json, frontier's weights/segmenter_paths_more.frontier_episodes_mean.stop.json (their thresholds: weights/README.md; the μ a rule thresholds is the map source's own: docs/policy.md)"
    pairs:
      - ["L2M baseline on L2M's inputs, fine-tuned seg., stop calibrated on episodes (bounds' midpoint)", "frontier exploration, fine-tuned seg., stop calibrated on its own episodes"]
      - ["frontier exploration, fine-tuned seg., stop calibrated on its own episodes", "frontier exploration, fine-tuned seg."]
extra_note: "Extra rows, not in the default run: `EXTRAS=1 tools/reproduce.sh` (or ROWS=…) makes them."
command: "tools/reproduce.sh (weights/README.md has the commands that made the shipped weights)"

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
