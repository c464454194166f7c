"""Plants and controllers from installed packages (entry points ``fomc.plants``,
``fomc.controllers``: :mod:`fomc.model.registry`).

The example package ``examples/fomc-van-der-pol`` is installed for real, offline, by pip into a
temporary folder (``pip install --no-deps --no-build-isolation --no-index --target``: pip builds
it with setuptools and writes its ``.dist-info``, entry points included), and found through
``importlib.metadata`` by processes that have that folder on their path: ``fomc validate`` (no
Taichi started) and ``fomc run`` of its study, in process and on a Dask worker. Test packages
written here declare broken, mistyped, misnamed and colliding plugins: each is refused in one
line naming the entry point and its package, and the other names work on.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from fomc.cli import main
from fomc.errors import FomcInputError
from fomc.model.controllers import CONTROLLERS, controller_class, controller_names
from fomc.model.plants import PLANTS, get_plant, plant_names
from fomc.model.problems import PROBLEMS
from fomc.provenance import plant_code_digest, plant_modules
from fomc.study.config import StudyErrors, load_study

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "fomc-van-der-pol"
STUDY = EXAMPLE / "van_der_pol.toml"
TABLE = "trajectories.parquet"


def _pip_install(sources: list[Path], target: Path, work: Path) -> None:
    """Install the packages at ``sources`` into ``target`` with pip, offline. pip builds from
    copies: setuptools writes build/ and *.egg-info into the folder it builds."""
    copies = []
    for source in sources:
        copy = work / "src" / source.name
        shutil.copytree(source, copy, ignore=shutil.ignore_patterns("build", "*.egg-info",
                                                                    "__pycache__"))  # fmt: skip
        copies.append(str(copy))
    command = [sys.executable, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
               "--no-deps", "--no-build-isolation", "--no-index", "--target", str(target),
               *copies]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    hint = ("(the test extra's setuptools>=70.1 builds it: pip install -e '.[test]')"
            if "bdist_wheel" in done.stderr or "setuptools" in done.stderr else "")  # fmt: skip
    assert done.returncode == 0, f"pip could not install {sources} {hint}\n{done.stderr[-3000:]}"


def _env(tmp: Path, *paths: Path) -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, paths), str(ROOT)]),
            "FOMC_CACHE_DIR": str(tmp / "cache"), "FOMC_THREADS": "1"}  # fmt: skip


@pytest.fixture(scope="module")
def example_site(tmp_path_factory) -> Path:
    """A folder holding the installed example package (``fomc_van_der_pol`` and its
    ``.dist-info``), as pip left it."""
    work = tmp_path_factory.mktemp("example")
    _pip_install([EXAMPLE], work / "site", work)
    return work / "site"


def _test_packages(where: Path) -> list[Path]:
    """Two packages declaring plugins, good and bad."""
    main_package = where / "fomc-test-plugins"
    (main_package / "fomc_test_plugins").mkdir(parents=True)
    (main_package / "pyproject.toml").write_text(textwrap.dedent("""\
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "fomc-test-plugins"
        version = "0.1.0"

        [project.entry-points."fomc.plants"]
        broken = "fomc_test_plugins_missing:PLANT"
        raises = "fomc_test_plugins.raises:PLANT"
        no_attribute = "fomc_test_plugins.wrong:NO_SUCH_PLANT"
        wrong_type = "fomc_test_plugins.wrong:NOT_A_PLANT"
        misnamed = "fomc_test_plugins.wrong:MISNAMED"
        duffing = "fomc_test_plugins.wrong:MISNAMED"
        twin = "fomc_test_plugins.wrong:MISNAMED"

        [project.entry-points."fomc.controllers"]
        quiet = "fomc_test_plugins.wrong:Quiet"
        not_a_controller = "fomc_test_plugins.wrong:NotAController"
        adaptive = "fomc_test_plugins.wrong:Quiet"
        """))  # fmt: skip
    (main_package / "fomc_test_plugins" / "__init__.py").write_text("")
    (main_package / "fomc_test_plugins" / "raises.py").write_text(
        'raise RuntimeError("the plugin\'s own\\nmistake")\n'
    )
    (main_package / "fomc_test_plugins" / "wrong.py").write_text(textwrap.dedent("""\
        from fomc.model.controllers.none import OpenLoop
        from fomc.model.plants.duffing import DUFFING

        NOT_A_PLANT = "duffing"
        MISNAMED = DUFFING  # a Plant whose name is "duffing"


        class NotAController:
            name = "not_a_controller"


        class Quiet(OpenLoop):
            name = "quiet"
        """))  # fmt: skip
    twin = where / "fomc-test-twin"
    (twin / "fomc_test_twin").mkdir(parents=True)
    (twin / "pyproject.toml").write_text(textwrap.dedent("""\
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "fomc-test-twin"
        version = "2.0"

        [project.entry-points."fomc.plants"]
        twin = "fomc_test_twin:TWIN"
        """))  # fmt: skip
    (twin / "fomc_test_twin" / "__init__.py").write_text("TWIN = None\n")
    return [main_package, twin]


@pytest.fixture(scope="module")
def test_site(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("test-plugins")
    _pip_install(_test_packages(work / "packages"), work / "site", work)
    return work / "site"


@pytest.fixture
def installed(monkeypatch):
    """``installed(site)``: ``site`` on this process's path, as if installed; afterwards the
    path, the modules imported from it and the registries' caches are as before."""
    sites = []

    def install(site: Path) -> None:
        sites.append(site)
        monkeypatch.syspath_prepend(str(site))
        for registry in (PLANTS, CONTROLLERS, PROBLEMS):
            registry.forget()

    yield install
    for name, module in list(sys.modules.items()):
        file = getattr(module, "__file__", None) or ""
        if any(file.startswith(str(site)) for site in sites):
            del sys.modules[name]
    monkeypatch.undo()
    for registry in (PLANTS, CONTROLLERS, PROBLEMS):
        registry.forget()


# -- the example package: validate, run, on a Dask worker -------------------------------------

_VALIDATE_THEN_RUN = """
import json, sys
from fomc.cli import main
from fomc.engine import runtime
from fomc.model.plants import plant_names
study, out, linear_study = sys.argv[1:]
validated = main(["validate", study])
no_runtime = runtime.current_runtime() is None
ran = main(["run", study, "--out", out, "--no-report", "--quiet"])
linear = main(["run", linear_study, "--out", out + "-linear", "--no-report", "--quiet"])
print(json.dumps({"names": plant_names(), "codes": [validated, ran, linear],
                  "no_runtime_after_validate": no_runtime}))
"""


@pytest.fixture(scope="module")
def local_run(example_site, tmp_path_factory):
    """The example's study validated and run by a process that has the package installed; and
    the same study with the linear controller, which needs an unstable orbit."""
    tmp = tmp_path_factory.mktemp("run")
    linear = tmp / "linear.toml"
    pyragas, linear_table = (
        '[controllers.pyragas]\nkind = "pyragas"',
        '[controllers.linear]\nkind = "linear"',
    )
    linear.write_text(STUDY.read_text().replace(pyragas, linear_table))
    assert 'kind = "linear"' in linear.read_text()
    done = subprocess.run(
        [sys.executable, "-c", _VALIDATE_THEN_RUN, str(STUDY), str(tmp / "out"), str(linear)],
        capture_output=True, text=True, env=_env(tmp, example_site), cwd=tmp, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr, tmp / "out"


def test_the_example_package_s_plant_is_listed_and_validates_without_starting_taichi(local_run):
    result, _, _ = local_run
    assert result["names"] == ["duffing", "gyro", "van_der_pol"]
    assert result["codes"][0] == 0
    assert result["no_runtime_after_validate"], "validating the plugin's study started Taichi"


def test_the_example_package_s_study_runs_with_a_row_per_trajectory_and_controller(local_run):
    result, _, out = local_run
    assert result["codes"][1] == 0
    table = pd.read_parquet(out / TABLE)
    assert len(table) == 8 * 2
    assert set(table["controller"]) == {"adaptive", "pyragas"}
    assert (table["status"] == "OK").all()
    assert {"theta_mu", "theta_k"} <= set(table.columns)  # the plugin's own parameter names
    assert table["theta_mu"].between(0.9, 1.1).all() and table["theta_mu"].nunique() == 8
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["resolved"]["cells"][0]["plant"]["system"] == "van_der_pol"


def test_the_orbit_search_runs_on_the_plugin_and_the_linear_controller_is_refused_clearly(
    local_run,
):
    """The forced oscillator's period-T orbit at these settings is stable: no target for the
    linear controller, said in one line naming the plant."""
    result, stderr, _ = local_run
    assert result["codes"][2] == 2
    errors = [line for line in stderr.splitlines() if line.startswith("fomc: error:")]
    assert len(errors) == 1 and "controllers.linear" in errors[0], stderr[-2000:]
    assert "orbit search of van_der_pol" in errors[0]
    assert "Traceback" not in stderr


@pytest.mark.slow
def test_a_dask_worker_with_the_package_installed_runs_its_chunks(
    local_run, example_site, tmp_path
):
    """A LocalCluster worker process, started by ``fomc run --workers 1`` in a process with
    the package on PYTHONPATH, finds the plugin itself (the task carries the study's source,
    not the plant) and computes the same table bitwise."""
    pytest.importorskip("distributed", reason="Dask is an optional extra: pip install 'fomc[dask]'")
    _, _, out = local_run
    command = [sys.executable, "-m", "fomc", "run", str(STUDY), "--workers", "1",
               "--out", str(tmp_path / "out"), "--no-report"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=600,
                          env=_env(tmp_path, example_site))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "chunks to the Dask cluster" in done.stdout + done.stderr
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "out" / TABLE), pd.read_parquet(out / TABLE), check_exact=True
    )


# -- in this process: provenance, names, the controller group ----------------------------------


def test_without_the_package_the_plant_is_an_unknown_system():
    with pytest.raises(StudyErrors) as raised:
        load_study(STUDY)
    assert [e.field for e in raised.value.errors] == ["plant.system"]
    with pytest.raises(FomcInputError) as raised:
        get_plant("van_der_pol")
    assert raised.value.field == "system"
    assert raised.value.allowed == "duffing, gyro"


def test_the_study_digest_hashes_the_plugin_plant_s_source(example_site, tmp_path, installed):
    site = tmp_path / "site"
    shutil.copytree(example_site, site)  # edited below
    installed(site)
    plant = get_plant("van_der_pol")
    assert plant_modules(plant) == ["fomc_van_der_pol"]
    assert Path(sys.modules["fomc_van_der_pol"].__file__).is_relative_to(site)
    before = load_study(STUDY)
    assert before.code_digests()["plants"] == {"van_der_pol": plant_code_digest(plant)}
    source = site / "fomc_van_der_pol" / "__init__.py"
    text = source.read_text()
    assert "    return 1.0\n" in text
    source.write_text(text.replace("    return 1.0\n", "    return 2.0\n"))  # the gain g
    after = load_study(STUDY)
    assert after.digest != before.digest
    assert after.code_digests()["plants"] != before.code_digests()["plants"]
    assert after.code_digests()["controllers"] == before.code_digests()["controllers"]


def test_plugin_names_are_listed_without_importing_them(test_site, installed):
    installed(test_site)
    assert plant_names() == ["broken", "duffing", "gyro", "misnamed", "no_attribute", "raises",
                             "twin", "wrong_type"]  # fmt: skip
    assert controller_names() == ["adaptive", "linear", "pyragas", "none", "handover",
                                  "not_a_controller", "quiet"]  # fmt: skip
    assert not [name for name in sys.modules if name.startswith("fomc_test_")]


def test_a_plugin_controller_is_found_and_validated_in_a_study(
    example_site, test_site, installed, tmp_path
):
    installed(example_site)
    installed(test_site)
    quiet = controller_class("quiet")
    assert quiet.__module__ == "fomc_test_plugins.wrong" and quiet.name == "quiet"
    study = tmp_path / "quiet.toml"
    adaptive = '[controllers.adaptive]\nkind = "adaptive"'  # a name the test package takes
    assert adaptive in STUDY.read_text()
    study.write_text(STUDY.read_text().replace(adaptive, '[controllers.q]\nkind = "quiet"'))
    digests = load_study(study).code_digests()
    assert set(digests["controllers"]) == {"pyragas", "quiet"}
    assert set(digests["plants"]) == {"van_der_pol"}
    assert get_plant("gyro").name == "gyro"  # fomc's own names work beside the bad plugins


@pytest.mark.parametrize(
    "registry, name, says",
    [
        (PLANTS, "broken", "does not load (ModuleNotFoundError: No module named "
                           "'fomc_test_plugins_missing')"),
        (PLANTS, "raises", "does not load (RuntimeError: the plugin's own mistake)"),
        (PLANTS, "no_attribute", "does not load (AttributeError:"),
        (PLANTS, "wrong_type", "gives 'duffing' (a str), not a fomc.model.plants.base.Plant"),
        (PLANTS, "misnamed", "gives a plant whose name is 'duffing': make the two the same"),
        (CONTROLLERS, "not_a_controller", "gives <class 'fomc_test_plugins.wrong.NotAController'>"
                                          " (a type), not a subclass of"),
    ],
    ids=["broken", "raises", "no_attribute", "wrong_type", "misnamed", "not_a_controller"],
)  # fmt: skip
def test_a_plugin_that_does_not_give_its_kind_is_one_line_naming_the_entry_point_and_package(
    test_site, installed, registry, name, says
):
    installed(test_site)
    with pytest.raises(FomcInputError) as raised:
        registry.get(name)
    error = raised.value
    assert error.field == registry.field and error.given == name
    message = str(error)
    assert "\n" not in message
    assert f"the entry point {name} = " in message and f"(group {registry.group})" in message
    assert "of the package fomc-test-plugins 0.1.0" in message
    assert says in message, message
    assert name not in error.allowed.split(";")[0].split(", ")  # the names that may work


@pytest.mark.parametrize(
    "registry, name, says",
    [
        (PLANTS, "duffing", "'duffing' is fomc's own plant and also the entry point duffing = "
                            "'fomc_test_plugins.wrong:MISNAMED' (group fomc.plants) of the package"
                            " fomc-test-plugins 0.1.0: rename it there or uninstall that package"),
        (CONTROLLERS, "adaptive", "'adaptive' is fomc's own controller and also the entry point "
                                  "adaptive = 'fomc_test_plugins.wrong:Quiet'"),
        (PLANTS, "twin", "'twin' is declared by 2 packages: the entry point twin = "
                         "'fomc_test_plugins.wrong:MISNAMED' (group fomc.plants) of the package "
                         "fomc-test-plugins 0.1.0 and the entry point twin = 'fomc_test_twin:TWIN'"
                         " (group fomc.plants) of the package fomc-test-twin 2.0: uninstall one"),
    ],
    ids=["a_built_in_plant", "a_built_in_controller", "two_packages"],
)  # fmt: skip
def test_a_name_taken_twice_is_refused_naming_the_packages(
    test_site, installed, registry, name, says
):
    installed(test_site)
    with pytest.raises(FomcInputError) as raised:
        registry.get(name)
    assert raised.value.field == registry.field and says in str(raised.value), str(raised.value)
    assert "\n" not in str(raised.value)


def test_the_command_line_says_a_broken_plugin_in_one_line_without_a_traceback(
    test_site, installed, tmp_path, capsys
):
    installed(test_site)
    study = tmp_path / "broken.toml"
    study.write_text(STUDY.read_text().replace('system = "van_der_pol"', 'system = "broken"'))
    assert main(["validate", str(study)]) == 2
    assert main(["upo", "--system", "wrong_type", "--out", str(tmp_path / "upo")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith("fomc: error: system: got 'broken'; allowed: ")
    assert "No module named 'fomc_test_plugins_missing'" in lines[0]
    assert lines[1].startswith("fomc: error: --system: got 'wrong_type'; allowed: ")
    assert "fomc-test-plugins 0.1.0" in lines[1]
    assert "not a fomc.model.plants.base.Plant" in lines[1]
    assert not (tmp_path / "upo").exists()
