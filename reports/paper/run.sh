#!/usr/bin/env bash
# Every run behind reports/paper/README.md. From the repository root: bash reports/paper/run.sh
set -euo pipefail
fomc=${FOMC:-.venv/bin/fomc}
all=adaptive,linear,pyragas,none
# the paper's Duffing scenario (a = 0.98, T = 2 pi, d = 0.2 cos 2t, controller on at 4T)
$fomc simulate --system duffing --controllers $all --t-end 150 --out reports/paper/duffing
# variants of the adaptive controller on the same plant (small time series, no figures)
v="--controllers adaptive --t-end 150 --save-every 50 --no-plot"
$fomc simulate --system duffing $v --set adaptive.memory_factor=0.9 --out reports/paper/duffing-variants/memory-0.9
$fomc simulate --system duffing $v --set adaptive.memory_factor=0.5 --out reports/paper/duffing-variants/memory-0.5
$fomc simulate --system duffing $v --set adaptive.switching=sgn --out reports/paper/duffing-variants/sgn
$fomc simulate --system duffing $v --set adaptive.switching=tanh --out reports/paper/duffing-variants/tanh
$fomc simulate --system duffing $v --no-disturbance --out reports/paper/duffing-variants/no-disturbance
$fomc simulate --system duffing $v --set adaptive.remark3=true --out reports/paper/duffing-variants/remark3
$fomc simulate --system duffing $v --set adaptive.t_on=37.69911184307752 --out reports/paper/duffing-variants/t_on-6T
$fomc simulate --system duffing --controllers linear,pyragas --t-end 150 --save-every 50 --no-plot --no-disturbance --out reports/paper/duffing-variants/no-disturbance-linear
$fomc upo --system duffing --out reports/paper/duffing-upo
$fomc simulate --system gyro --controllers adaptive,none --t-end 100 --harmonics 64 --out reports/paper/gyro
$fomc upo --system gyro --harmonics 64 --out reports/paper/gyro-upo || true   # exit 1: no unstable orbit
