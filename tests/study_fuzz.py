"""A generator of malformed (and a few valid) study files, for the validation tests.

Each case is ``(label, content)``: ``content`` is ``bytes`` (a file's raw content) or a ``dict``
(a parsed study, given to :func:`fomc.study.config.study_from_mapping` directly, or written as
TOML by :func:`to_toml`). Kinds, each seeded so that a failure names a reproducible case:

- raw files: empty, whitespace, random bytes, binary junk, Latin-1 and UTF-16 text, NUL bytes,
  invalid TOML, a 5000-digit integer, huge files;
- nesting: arrays, inline tables and dotted keys 10^4 (and 10^5 in a mapping) levels deep;
- every leaf of a valid study replaced by each of a set of junk values (huge and tiny numbers,
  10^400, infinities, NaN, "1e999T", lists, tables, booleans, long strings);
- unknown keys in every table, tables replaced by scalars, required keys removed;
- sweeps: thousands of values, grids beyond the cell cap, list and table values, repeated values,
  study-wide paths, odd paths;
- random mutations of a valid study (several at once), of the Duffing and the Gyro plant;
- the per-quantity syntax (``QUANTITIES``): junk at every leaf of its ``[uncertainty]``, unknown
  quantity names, every law with missing and junk parameters, designs and design files that are
  junk, mutations (:func:`quantity_cases`).
"""

from __future__ import annotations

import copy
import json
import math
import random

BASE = {
    "study": {"name": "fuzz", "seed": 3, "trajectories": 4, "description": "fuzzed"},
    "plant": {"system": "duffing", "alpha": 0.98, "harmonics": 16, "orbit_rule": "shadowed"},
    "time": {"dt": 0.01, "t_end": "4T", "control_on": "1T"},
    "uncertainty": {
        "theta": {"distribution": "uniform", "relative": 0.1},
        "initial_state": {"distribution": "uniform", "low": [-1.0, -1.0], "high": [1.0, 1.0]},
        "disturbance": {
            "components": 1,
            "bias": 0.0,
            "amplitude": {"distribution": "uniform", "low": 0.0, "high": 0.2},
            "frequency": {"distribution": "normal", "mean": 2.0, "std": 0.1},
            "phase": {"distribution": "uniform", "low": 0.0, "high": 6.28},
        },
    },
    "controllers": {
        "adaptive": {"kind": "adaptive", "switching": {"kind": "sat", "delta": 0.05}, "mu": 0.5},
        "linear": {"kind": "linear", "gains": "auto", "bandwidth": 2.0},
        "pyragas": {"kind": "pyragas", "gains": [0.0, 1.0], "divide_by_g": True},
    },
    "metrics": {"tolerance": 0.05, "steady_window": "1T", "reference": "nominal"},
    "engine": {
        "memory": {"kind": "compressed", "tolerance": 1e-10},
        "chunk": 4,
        "samples": 1,
        "sample_every": 10,
        "keep": [2],
    },
    "sweep": {"uncertainty.disturbance.amplitude.high": [0.0, 0.2]},
}

#: BASE with the per-quantity syntax: a law of every kind by name, a sampled order, switch-on and
#: controller setting, and a Sobol' design (fomc.study.uncertainty).
QUANTITIES = copy.deepcopy(BASE)
QUANTITIES["uncertainty"] = {
    "design": "sobol",
    "theta": {"distribution": "uniform", "relative": 0.1},
    "quantities": {
        "theta1": {"distribution": "uniform", "low": -1.2, "high": -0.8},
        "theta2": {"distribution": "normal", "relative": 0.05},
        "theta3": 0.15,
        "theta4": {"distribution": "truncated-normal", "mean": 0.3, "std": 0.05, "low": 0.2,
                   "high": 0.4},
        "x0_1": {"distribution": "lognormal", "median": 0.5, "sigma": 0.2},
        "x0_2": {"distribution": "fixed", "value": 0.1},
        "disturbance1_amplitude": {"distribution": "choice", "values": [0.0, 0.1],
                                   "weights": [1.0, 3.0]},
        "disturbance1_frequency": {"distribution": "uniform", "low": 0.5, "high": 3.0},
        "disturbance_bias": {"distribution": "normal", "mean": 0.0, "std": 0.01},
        "alpha": {"distribution": "choice", "values": [0.96, 0.98]},
        "control_on": {"distribution": "uniform", "low": "0.5T", "high": "1.5T"},
        "linear_bandwidth": {"distribution": "uniform", "relative": 0.5},
        "adaptive_mu": {"distribution": "choice", "values": [0.25, 0.5]},
    },
}  # fmt: skip
QUANTITIES["sweep"] = {"metrics.tolerance": [0.05, 0.1]}

JUNK = [
    None,
    True,
    False,
    0,
    -1,
    2**63,
    -(2**63),
    10**400,
    -(10**400),
    1e308,
    1.7e308,
    -1.7e308,
    5e-324,
    -0.0,
    math.inf,
    -math.inf,
    math.nan,
    "",
    "x",
    "1e999T",
    "-1T",
    "nanT",
    "infT",
    "1e-999T",
    "9" * 400 + "T",
    "index:99",
    "index:abc",
    "biggest",
    "\n",
    "a" * 5000,
    [],
    [[]],
    [1, [2, [3]]],
    [math.inf, math.nan],
    {},
    {"a": {"b": {}}},
    {"distribution": "uniform", "low": 10**400, "high": math.inf},
    {"kind": ["sat"]},
]


def leaves(data, path=()):
    """Every (path tuple, value) of the tables' leaves, lists included as leaves."""
    if isinstance(data, dict) and data:
        for key, value in data.items():
            yield from leaves(value, (*path, key))
    else:
        yield path, data


def tables(data, path=()):
    """Every table's path (the root included)."""
    if isinstance(data, dict):
        yield path
        for key, value in data.items():
            yield from tables(value, (*path, key))


def with_value(data, path, value):
    out = copy.deepcopy(data)
    node = out
    for part in path[:-1]:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[path[-1]] = value
    return out


def without(data, path):
    out = copy.deepcopy(data)
    node = out
    for part in path[:-1]:
        node = node[part]
    node.pop(path[-1], None)
    return out


def deep_list(depth: int):
    """[[[ ... ]]] ``depth`` levels deep, built without recursion."""
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


def deep_table(depth: int):
    value: dict = {}
    for _ in range(depth):
        value = {"a": value}
    return value


def raw_cases(seed: int = 0):
    """Files whose bytes are the problem."""
    generator = random.Random(seed)
    valid = to_toml(BASE).encode()
    yield "empty file", b""
    yield "whitespace only", b"   \n\t\n"
    yield "a comment only", b"# nothing here\n"
    yield "NUL bytes", b"\x00" * 64
    yield "binary junk", bytes(range(256)) * 4
    yield "gzip header", b"\x1f\x8b\x08\x00" + bytes(60)
    yield "PNG header", b"\x89PNG\r\n\x1a\n" + bytes(40)
    yield "UTF-16 text", to_toml(BASE).encode("utf-16")
    yield (
        "Latin-1 text",
        to_toml(with_value(BASE, ("study", "description"), "café")).encode("latin-1"),
    )
    yield "UTF-8 BOM", b"\xef\xbb\xbf" + valid
    yield "valid then junk bytes", valid + b"\xff\xfe\x00"
    yield "truncated valid file", valid[: len(valid) // 2]
    yield "5000-digit integer", b"[study]\nseed = " + b"9" * 5000 + b"\n"
    yield "400-digit float", b"[plant]\nalpha = " + b"9" * 400 + b".0\n"
    yield "huge file", b"# " + b"x" * (2 * 1024 * 1024) + b"\n"
    yield "many keys", b"[study]\n" + b"".join(b"k%d = 1\n" % i for i in range(30_000))
    yield "deep arrays", b"a = " + b"[" * 10_000 + b"]" * 10_000 + b"\n"
    yield "deep inline tables", b"a = " + b"{b = " * 10_000 + b"1" + b"}" * 10_000 + b"\n"
    yield "deep dotted key", b".".join([b"a"] * 10_000) + b" = 1\n"
    yield "deep table headers", b"[" + b".".join([b"a"] * 10_000) + b"]\n"
    yield "unclosed array", b"[study]\nseed = [1, 2\n"
    yield "duplicate table", b"[study]\n[study]\n"
    for index in range(40):
        size = generator.choice([1, 7, 64, 512, 4096])
        yield f"random bytes #{index}", bytes(generator.getrandbits(8) for _ in range(size))
    for index in range(30):  # valid file with a few bytes flipped
        content = bytearray(valid)
        for _ in range(generator.randint(1, 6)):
            content[generator.randrange(len(content))] = generator.getrandbits(8)
        yield f"flipped bytes #{index}", bytes(content)


def mapping_cases(seed: int = 0):
    """Parsed studies that are wrong (and a few mutations that stay valid)."""
    generator = random.Random(seed)
    yield "not a table", [1, 2]
    yield "a string", "study"
    yield "empty table", {}
    yield "deep list value", with_value(BASE, ("study", "description"), deep_list(100_000))
    yield "deep table value", with_value(BASE, ("plant", "constants"), deep_table(100_000))
    yield "deep sweep value", with_value(BASE, ("sweep", "plant.alpha"), deep_list(10_000))
    yield "wide list", with_value(BASE, ("engine", "keep"), list(range(50_000)))
    for path, _ in leaves(BASE):
        for value in JUNK:
            yield f"{'.'.join(path)} = {value!r:.40}", with_value(BASE, path, value)
    for path in tables(BASE):
        prefix = ".".join(path) or "(top)"
        yield f"unknown key in {prefix}", with_value(BASE, (*path, "colour"), 3)
        yield f"odd key in {prefix}", with_value(BASE, (*path, "a\nb" * 100), {"x": 1})
        if path:
            yield f"{prefix} removed", without(BASE, path)
            for value in (1, "x", [1, 2], 10**400, math.nan):
                yield f"{prefix} = {value!r:.20}", with_value(BASE, path, value)
    for name in ("study", "plant", "controllers", "time"):
        yield f"no [{name}]", without(BASE, (name,))
    yield from _sweep_cases()
    yield from quantity_cases(seed)
    for index in range(200):
        data = copy.deepcopy(BASE)
        for _ in range(generator.randint(1, 4)):
            data = _mutate(generator, data)
        yield f"mutation #{index}", data
    gyro = with_value(BASE, ("plant",), {"system": "gyro", "harmonics": 16})
    yield "gyro", gyro
    for name in ("f_amp", "omega"):
        for value in (0.0, -1.0, 1e300, 10**400, math.nan, "x", [1.0]):
            yield f"gyro {name} = {value!r:.20}", with_value(gyro, ("plant", "constants", name),
                                                             value)  # fmt: skip
    for index in range(60):
        data = copy.deepcopy(gyro)
        for _ in range(generator.randint(1, 3)):
            data = _mutate(generator, data)
        yield f"gyro mutation #{index}", data


def quantity_cases(seed: int = 0):
    """The per-quantity syntax and designs: junk at every leaf of QUANTITIES' [uncertainty],
    unknown and odd quantity names, every law kind with missing and junk parameters, designs of
    every name and junk, design files that are not there or not tables, random mutations."""
    generator = random.Random(seed + 1)
    yield "quantities", QUANTITIES
    for path, _ in leaves(QUANTITIES["uncertainty"], ("uncertainty",)):
        for value in generator.sample(JUNK, 12):  # (every junk value at every leaf: BASE's)
            yield f"{'.'.join(path)} = {value!r:.40}", with_value(QUANTITIES, path, value)
    where = ("uncertainty", "quantities")
    for name in ("theta0", "theta5", "x0_0", "x0_3", "disturbance4_amplitude", "disturbance0_phase",
                 "disturbance_bias_x", "adaptive_eta", "adaptive_t_on", "pyragas_gains",
                 "nobody_mu", "linear_", "_mu", "", "a" * 5000, "alpha.x", "theta_psi2"):
        yield f"quantity {name[:20]!r}", with_value(QUANTITIES, (*where, name), 0.1)
    kinds = ("fixed", "uniform", "normal", "truncated-normal", "lognormal", "choice", "beta", "")
    parameters = ("value", "low", "high", "mean", "std", "median", "sigma", "values", "weights",
                  "relative", "colour")
    for name in ("theta1", "x0_1", "disturbance2_frequency", "alpha", "control_on",
                 "linear_bandwidth", "adaptive_u_max", "adaptive_delta"):
        for kind in kinds:
            yield f"{name} {kind} bare", with_value(QUANTITIES, (*where, name),
                                                    {"distribution": kind})
            for _ in range(4):  # a few laws with some parameters, one of them junk
                parameter = generator.choice(parameters)
                value = generator.choice([*JUNK, 0.5, -0.5, [0.5, 0.6], "2T", "0.7T"])
                law = {"distribution": kind, "low": 0.1, "high": 0.2, "mean": 0.15,
                       "std": 0.01, "median": 0.15, "sigma": 0.1, "values": [0.1, 0.2]}
                law = {k: v for k, v in law.items() if generator.random() < 0.7}
                law["distribution"] = kind
                law[parameter] = value
                yield (f"{name} {kind} {parameter} = {value!r:.30}",
                       with_value(QUANTITIES, (*where, name), law))
    for design in ("monte-carlo", "latin-hypercube", "sobol", "Sobol", "qmc", 3, [], {},
                   {"file": ""}, {"file": "none.csv"}, {"file": "/dev/null"},
                   {"file": "/dev/zero.csv"}, {"file": "/proc/self/status"}, {"file": "."},
                   {"file": "/"}, {"file": "x.parquet", "rows": 3}, {"rows": 3},
                   {"file": ["a.csv"]}, {"file": "a" * 5000 + ".csv"}):
        yield f"design = {design!r:.40}", with_value(QUANTITIES, ("uncertainty", "design"),
                                                     design)
    yield "a sweep of designs", with_value(QUANTITIES, ("sweep",), {"uncertainty.design": [
        "monte-carlo", "sobol", "latin-hypercube"]})  # fmt: skip
    yield "a sweep of a law's bound", with_value(QUANTITIES, ("sweep",), {
        "uncertainty.quantities.theta1.high": [-0.9, -0.8]})  # fmt: skip
    yield "a sweep of a sampled setting", with_value(QUANTITIES, ("sweep",), {
        "controllers.linear.bandwidth": [1.0, 2.0]})  # fmt: skip
    for index in range(120):
        data = copy.deepcopy(QUANTITIES)
        for _ in range(generator.randint(1, 4)):
            data = _mutate(generator, data)
        yield f"quantities mutation #{index}", data


def _sweep_cases():
    def sweep(table):
        return with_value(BASE, ("sweep",), table)

    alphas = [round(0.5 + 1e-4 * i, 4) for i in range(5000)]
    yield "sweep of 5000 alphas", sweep({"plant.alpha": alphas})
    yield "sweep of 1001 alphas", sweep({"plant.alpha": alphas[:1001]})
    yield "sweep grid 40 x 40", sweep({"plant.alpha": alphas[:40], "metrics.tolerance":
                                       [0.01 * (i + 1) for i in range(40)]})  # fmt: skip
    yield "sweep grid 20 x 20 x 20", sweep(
        {"plant.alpha": alphas[:20], "metrics.tolerance": [0.01 * (i + 1) for i in range(20)],
         "uncertainty.theta.relative": [0.01 * i for i in range(20)]}
    )  # fmt: skip
    yield (
        "sweep of 1000 alphas, all out of range",
        sweep({"plant.alpha": [1.0 + 1e-3 * (i + 1) for i in range(1000)]}),
    )
    yield (
        "sweep of 1000 alphas, every other out of range",
        sweep({"plant.alpha": [0.9 + 1e-4 * i if i % 2 else 1.5 + 1e-4 * i for i in range(1000)]}),
    )
    yield "sweep values are lists", sweep({"plant.alpha": [[0.9], [0.95]]})
    yield "sweep values are tables", sweep({"plant.alpha": [{"a": 1}, {"b": 2}]})
    yield "sweep value repeated", sweep({"plant.alpha": [0.9, 0.9]})
    yield "sweep value not a list", sweep({"plant.alpha": 0.9})
    yield "sweep value empty", sweep({"plant.alpha": []})
    yield "sweep values NaN", sweep({"plant.alpha": [math.nan, math.inf]})
    yield "sweep values huge", sweep({"plant.alpha": [10**400, -(10**400)]})
    yield "sweep of 1e999T", sweep({"time.t_end": ["4T", "1e999T"]})
    for path in ("study.seed", "study.trajectories", "study.name", "study.description",
                 "engine.chunk", "engine.memory", "engine.samples", "engine.sample_every",
                 "engine.keep", "sweep", "sweep.x", "study"):  # fmt: skip
        yield f"sweep of {path}", sweep({path: [1, 2]})
    for path in ("", ".", "..", "plant..alpha", "plant.alpha.x", "nothing.here", "plant",
                 "uncertainty.initial_state.low", "controllers.adaptive", "a" * 5000):  # fmt: skip
        yield f"sweep path {path[:20]!r}", sweep({path: [1, 2]})
    yield "sweep not a table", sweep([1, 2])


def _mutate(generator: random.Random, data: dict) -> dict:
    paths = [path for path, _ in leaves(data) if path]
    if not paths:
        return data
    path = generator.choice(paths)
    action = generator.randrange(5)
    if action == 0:
        return with_value(data, path, generator.choice(JUNK))
    if action == 1:
        return without(data, path)
    if action == 2:  # a number scaled far out
        value = generator.choice([1e300, -1e300, 1e-300, 10**30, -(10**30)])
        return with_value(data, path, value)
    if action == 3:  # a neighbour's value
        return with_value(data, path, copy.deepcopy(dict(leaves(data))[generator.choice(paths)]))
    return with_value(data, (*path[:-1], generator.choice(["kind", "x", "low", "mean"])), 1)


def toml_value(value) -> str:
    """``value`` as a TOML inline value (floats round trip; inf and nan as TOML spells them)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in
                               value.items()) + "}"  # fmt: skip
    raise TypeError(f"no TOML for {type(value).__name__}")


def to_toml(data: dict) -> str:
    """A study mapping as TOML text: one ``[table]`` per top-level table, inline values below."""
    lines = []
    for name, table in data.items():
        if isinstance(table, dict):
            lines.append(f"[{json.dumps(str(name))}]")
            lines.extend(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in table.items())
        else:
            lines.insert(0, f"{json.dumps(str(name))} = {toml_value(table)}")
    return "\n".join(lines) + "\n"
