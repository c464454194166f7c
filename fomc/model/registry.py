"""Things found by name (plants, controllers, reference problems): fomc's own, listed in code,
plus those that installed packages declare under an entry-point group.

A package adds a plant by declaring, in its ``pyproject.toml``,

    [project.entry-points."fomc.plants"]
    van_der_pol = "my_package.module:VAN_DER_POL"

(``examples/fomc-van-der-pol`` is a complete one). Once it is installed, ``system =
"van_der_pol"`` names it in a study file, on the client and on every Dask worker where the
package is installed too. Controllers are declared under ``fomc.controllers`` (a subclass of
:class:`~fomc.model.controllers.base.Controller`), reference problems under ``fomc.problems``.

- fomc's own names are a table in code (an editable install's metadata may be older than the
  code, so they never depend on it); entry points add to it.
- Nothing is imported to list the names: the installed packages' metadata is read once per
  process, and a plugin's module is imported only when its name is looked up (so validating a
  study that names a plugin imports its module, which makes Taichi functions but starts no Taichi
  runtime, exactly like fomc's own plants).
- Every failure is a :class:`~fomc.errors.FomcInputError` naming the field (``system``,
  ``controller``, ``problem``): an unknown name lists the names there are; a plugin that fails to
  import, gives an object of the wrong type or a name other than its own says which entry point
  of which package, in one line; a plugin that takes a name fomc already has (or that two
  packages both declare) is refused when that name is looked up, naming the packages. The other
  names work on.
"""

from __future__ import annotations

from collections.abc import Callable, MutableMapping
from dataclasses import dataclass
from importlib import import_module, metadata

from fomc.errors import FomcInputError, shown

#: The longest part of a plugin's own error message that an error line repeats, in characters.
MAX_REASON = 300


def _one_line(text: str, limit: int = MAX_REASON) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass(frozen=True)
class Plugin:
    """One entry point of one installed package (nothing imported yet)."""

    name: str
    value: str
    group: str
    package: str  # "name version" of the distribution that declares it
    entry_point: metadata.EntryPoint

    def where(self) -> str:
        return (f"the entry point {self.name} = {self.value!r} (group {self.group}) of the "
                f"package {self.package}")  # fmt: skip


def _package(entry_point: metadata.EntryPoint) -> str:
    dist = getattr(entry_point, "dist", None)
    if dist is None:
        return "<an unknown package>"
    try:
        return f"{dist.name} {dist.version}"
    except Exception:  # metadata without a Name or Version field
        return "<a package without a name>"


class Registry:
    """The names of one kind of thing: ``builtins`` (name -> ``"module:ATTRIBUTE"``, read at
    each look-up, so the table may be changed in place) and the entry points of ``group``.

    ``accepts(obj)`` says whether a plugin's object is of the right kind (``expected`` says it in
    words); a plugin's object must also carry its own name (``obj.name == name``: a controller's
    ``name`` is what a study's ``kind`` says, a plant's names its orbit cache)."""

    def __init__(
        self,
        *,
        group: str,
        field: str,
        kind: str,
        builtins: MutableMapping[str, str],
        accepts: Callable[[object], bool],
        expected: str,
        sort_names: bool = True,
    ) -> None:
        self.group, self.field, self.kind = group, field, kind
        self.builtins = builtins
        self.accepts, self.expected = accepts, expected
        self.sort_names = sort_names
        self._plugins: dict[str, list[Plugin]] | None = None
        self._loaded: dict[tuple[str, str, str], object] = {}

    # -- discovery ----------------------------------------------------------------------------

    def plugins(self) -> dict[str, list[Plugin]]:
        """Name -> the entry points declaring it (read once, cached: :meth:`forget` reads
        again). One that points at exactly fomc's own object of that name is left out: fomc
        declaring its built-ins some day is no collision. Metadata that cannot be read is a
        FomcInputError."""
        if self._plugins is None:
            found: dict[str, list[Plugin]] = {}
            try:
                entry_points = list(metadata.entry_points(group=self.group))
            except Exception as error:  # an installed package's entry_points.txt is malformed
                raise FomcInputError(
                    self.field, f"the installed packages' entry points ({self.group})",
                    f"readable package metadata ({_one_line(f'{type(error).__name__}: {error}')})",
                ) from None  # fmt: skip
            for entry_point in entry_points:
                if self.builtins.get(entry_point.name) == entry_point.value.replace(" ", ""):
                    continue
                plugin = Plugin(entry_point.name, entry_point.value, self.group,
                                _package(entry_point), entry_point)  # fmt: skip
                found.setdefault(plugin.name, []).append(plugin)
            for declared in found.values():  # messages name the packages in a fixed order
                declared.sort(key=lambda plugin: plugin.package)
            self._plugins = found
        return self._plugins

    def forget(self) -> None:
        """Read the installed packages again at the next look-up (after installing one in a
        running process; tests)."""
        self._plugins = None
        self._loaded.clear()

    def names(self) -> list[str]:
        """fomc's own names and the plugins' (each once, a collision included): never imports
        anything, never raises."""
        try:
            extra = sorted(set(self.plugins()) - set(self.builtins))
        except Exception:  # unreadable metadata must not stop fomc --help; get() will say why
            extra = []
        if self.sort_names:
            return sorted([*self.builtins, *extra])
        return [*self.builtins, *extra]

    # -- look-up ------------------------------------------------------------------------------

    def get(self, name: str):
        """The object named ``name``; any failure is a one-line FomcInputError naming
        :attr:`field`."""
        if not isinstance(name, str):
            raise FomcInputError(self.field, name, ", ".join(self.names()))
        declared = self.plugins().get(name, [])
        if name in self.builtins:
            if declared:
                self._refuse(name, f"{name!r} is fomc's own {self.kind} and also "
                             + " and ".join(p.where() for p in declared)
                             + ": rename it there or uninstall that package")  # fmt: skip
            module, attribute = self.builtins[name].split(":")
            return getattr(import_module(module), attribute)
        if not declared:
            raise FomcInputError(self.field, name, ", ".join(self.names()))
        if len(declared) > 1:
            self._refuse(name, f"{name!r} is declared by {len(declared)} packages: "
                         + " and ".join(p.where() for p in declared)
                         + ": uninstall one of those packages")  # fmt: skip
        return self._load(declared[0])

    def _load(self, plugin: Plugin):
        key = (plugin.name, plugin.value, plugin.package)
        if key in self._loaded:
            return self._loaded[key]
        try:
            obj = plugin.entry_point.load()
        except Exception as error:  # whatever the plugin's import raised: the user's to fix
            reason = _one_line(f"{type(error).__name__}: {error}")
            self._refuse(plugin.name, f"{plugin.where()} does not load ({reason})")
        if not self.accepts(obj):
            self._refuse(plugin.name, f"{plugin.where()} gives {shown(obj)} (a "
                         f"{type(obj).__name__}), not {self.expected}")  # fmt: skip
        own = getattr(obj, "name", None)
        if own != plugin.name:
            self._refuse(plugin.name, f"{plugin.where()} gives a {self.kind} whose name is "
                         f"{shown(own)}: make the two the same")  # fmt: skip
        self._loaded[key] = obj
        return obj

    def _refuse(self, name: str, why: str):
        others = ", ".join(n for n in self.names() if n != name) or "none"
        raise FomcInputError(self.field, name, f"{_one_line(others)}; {_one_line(why, 1000)}")
