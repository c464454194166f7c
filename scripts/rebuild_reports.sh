#!/usr/bin/env bash
# Rebuild the committed reports under reports/: the one command meant to write there.
#
#   bash scripts/rebuild_reports.sh                   # every shipped study, then reports/paper
#   bash scripts/rebuild_reports.sh quickstart paper  # only those named ("paper": reports/paper)
#
# Every other command writes to the gitignored runs/ by default. Each shipped study runs with
# --out reports/<name> --force: fomc deletes only the files its previous run wrote there (the
# chunks, the table, the samples, the report files its manifest lists) and writes them anew.
# reports/paper/ is written by reports/paper/run.sh (fomc simulate / upo / chaos with --out).
# Review the diff and commit it on purpose. Time on the 2-core development machine (an AMD EPYC
# since December 24 2026): 6.7 minutes in all, the studies 2.7 of them (duffing_robustness
# 35 s, gyro_robustness 60 s, alpha_sweep 19 s, duffing_parameters 14 s, duffing_sensitivity 10 s:
# their cost lines), the rest reports/paper.
# FOMC: the fomc command (default .venv/bin/fomc).
set -euo pipefail
cd "$(dirname "$0")/.."
fomc=${FOMC:-.venv/bin/fomc}
# the studies whose reports ship (README, "Studies that ship"); duffing_10k is a timing study
names=(quickstart paper_duffing paper_gyro alpha_sweep duffing_robustness gyro_robustness
       duffing_parameters duffing_sensitivity paper)
if [ "$#" -gt 0 ]; then names=("$@"); fi
for name in "${names[@]}"; do
    if [ "$name" = paper ]; then
        FOMC="$fomc" bash reports/paper/run.sh
    elif [ "$name" = duffing_sensitivity ]; then  # a sensitivity analysis (its own folder marker)
        $fomc sensitivity "studies/$name.toml" --out "reports/$name" --quiet
    else
        $fomc run "studies/$name.toml" --out "reports/$name" --force --quiet
    fi
done
