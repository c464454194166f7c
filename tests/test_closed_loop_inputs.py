"""Bad controller and scenario settings give one clear error naming the field (library and CLI)."""

import pytest

from fomc import cli
from fomc.errors import FomcInputError
from fomc.model.controllers import controller_class
from fomc.model.controllers.adaptive import Adaptive, matignon_roots
from fomc.model.controllers.linear import Linear
from fomc.model.controllers.pyragas import Pyragas
from fomc.model.plants import get_plant

DUFFING = get_plant("duffing")


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        (
            Adaptive(eta=(1.0, -1.0)),
            "adaptive.eta",
        ),  # lambda^2 - lambda + 1: |arg| = pi/3 < 0.98 pi/2
        (Adaptive(eta=(1.0, 2.0, 3.0)), "adaptive.eta"),
        (Adaptive(delta=0.0), "adaptive.delta"),
        (Adaptive(delta=-1.0, switching="tanh"), "adaptive.delta"),
        (Adaptive(switching="sigmoid"), "adaptive.switching"),
        (Adaptive(gamma=(1.0, -1.0, 1.0, 1.0)), "adaptive.gamma"),
        (Adaptive(mu=0.0), "adaptive.mu"),
        (Adaptive(memory_factor=1.5), "adaptive.memory_factor"),
        (Adaptive(u_max=0.0), "adaptive.u_max"),
        (Pyragas(gains=(0.0, -1.0)), "pyragas.gains"),
        (Linear(gains=(-2.0, 1.0)), "linear.gains"),
        (Linear(bandwidth=0.0), "linear.bandwidth"),
    ],
)
def test_invalid_controller_settings(settings, field):
    with pytest.raises(FomcInputError) as caught:
        settings.check(DUFFING)
    assert caught.value.field == field


def test_matignon_check_is_the_papers_condition():
    _, margin = matignon_roots((4.0, 4.0), 0.98)
    assert margin == pytest.approx(3.14159265 - 0.98 * 3.14159265 / 2, rel=1e-6)
    _, margin = matignon_roots((1.0, -1.0), 0.98)  # roots at arg +-pi/3
    assert margin < 0
    _, margin = matignon_roots((1.0, -1.0), 0.5)  # ... which is stable at a = 0.5
    assert margin > 0


def test_unknown_names():
    with pytest.raises(FomcInputError):
        controller_class("smc")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--system", "lorenz"], "system: got 'lorenz'"),
        (["simulate", "--controllers", "adaptive,smc"], "--controllers: got 'smc'"),
        (["simulate", "--set", "adaptive.delta=0"], "adaptive.delta"),
        (["simulate", "--set", "adaptive.eta=1,-1"], "Matignon"),
        (["simulate", "--set", "pyragas.gains=0,-1", "--controllers", "pyragas"], "pyragas.gains"),
        (["simulate", "--set", "constants.nope=1"], "constants.nope"),
        (["upo", "--system", "duffing", "--rule", "best"], "rule: got 'best'"),
        (["simulate", "--scenario", "nope"], "scenario: got 'nope'"),
    ],
)
def test_cli_errors_are_one_line_with_status_2(argv, message, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1
