#!/usr/bin/env bash
# Rebuild the committed reports under reports/: the one command that writes there.
#
#   bash scripts/rebuild_reports.sh            # every shipped study, then reports/paper
#   bash scripts/rebuild_reports.sh quickstart # only the studies named
#
# Every other command writes to the gitignored runs/ by default. Each shipped study runs with
# --out reports/<name> --force: fomc deletes only the files its previous run wrote there (the
# chunks, the table, the samples, the report files its manifest lists) and writes them anew.
# Commit the result on purpose. Time on the 2-core development machine: about 10 minutes for the
# studies (duffing_robustness 163 s, gyro_robustness 179 s) plus reports/paper/run.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
fomc=${FOMC:-.venv/bin/fomc}
# the studies whose reports ship (README "Studies that ship"); duffing_10k is a timing study
shipped=(quickstart paper_duffing paper_gyro alpha_sweep duffing_robustness gyro_robustness)
if [ "$#" -gt 0 ]; then shipped=("$@"); fi
for name in "${shipped[@]}"; do
    $fomc run "studies/$name.toml" --out "reports/$name" --force --quiet
done
if [ "$#" -eq 0 ]; then
    FOMC="$fomc" bash reports/paper/run.sh   # fomc simulate / upo / chaos into reports/paper/
fi
