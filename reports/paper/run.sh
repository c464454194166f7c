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
# is the open loop chaotic? (verdict.json, and a bifurcation diagram over f_amp for the gyro)
$fomc chaos --system duffing --out reports/paper/chaos/duffing-0.98
$fomc chaos --system duffing --scenario chaos-statement --out reports/paper/chaos/duffing-0.96
$fomc chaos --system gyro --out reports/paper/chaos/gyro-printed
$fomc chaos --system gyro --set omega=2 --out reports/paper/chaos/gyro-omega2
$fomc chaos --system gyro --scenario chaotic --sweep f_amp:38:46:33 --out reports/paper/chaos/gyro-chaotic
# the FO gyro where it is chaotic (a = 0.97, omega = 2, f_amp = 42), T = 2 pi, and T = 4 pi
$fomc simulate --system gyro --scenario chaotic --controllers $all --t-end 150 --out reports/paper/gyro-chaotic
$fomc upo --system gyro --scenario chaotic --out reports/paper/gyro-chaotic-upo
$fomc simulate --system gyro --scenario chaotic --period 12.566370614359172 --controllers adaptive,linear --t-end 150 --save-every 50 --no-plot --out reports/paper/gyro-chaotic-variants/T-4pi
$fomc simulate --system gyro --scenario chaotic $v --no-disturbance --out reports/paper/gyro-chaotic-variants/no-disturbance
# the objections (issue 17): every open design choice over 600 s, the hand-over, the conditioning
py=${PYTHON:-.venv/bin/python}
$py reports/paper/design_choices.py --out reports/paper/design-choices
$py reports/paper/handover.py --out reports/paper/handover
$py reports/paper/conditioning.py --out reports/paper/conditioning
