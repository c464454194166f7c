"""Declared parameter blocks: the only place a position in a kernel's parameter row is known.

A trajectory's parameters reach the Taichi kernel as one row of a ``(B, width)`` float64 array.
Each part of the closed loop declares the fields it needs as a :class:`Block` (the disturbance its
bias and tones, the loop its delay and switch-on, each controller its settings, the metrics
observer its tolerance and windows); a :class:`Layout` places blocks one after the other and
answers both questions the rest of fomc asks of it:

- NumPy side: :meth:`Layout.row` encodes a mapping ``{block: {field: value}}`` into a row, refusing
  a missing, unknown or wrongly sized field; :meth:`Block.decode` reads one back;
- Taichi side: :meth:`Layout.at` gives the column of a field as a Python ``int``, which a
  ``ti.func`` closes over as a compile-time constant (``params[traj, at_gamma_k]``).

So no module computes another module's offsets: swapping two fields of a block changes the
encoder and the kernels' constants together, and a row built for one layout cannot be read by
another without an error.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Block:
    """A named, ordered list of fields; a field is a name (one number) or ``(name, size)``.

    ``Block("loop", "delay_steps", "period", "t_on", "u_max")``;
    ``Block("adaptive", ("eta", 2), ("gamma", 4), "mu", ...)``.
    """

    name: str
    fields: tuple[tuple[str, int], ...]

    def __init__(self, name: str, *fields: str | tuple[str, int]) -> None:
        pairs = tuple((f, 1) if isinstance(f, str) else (str(f[0]), int(f[1])) for f in fields)
        names = [n for n, _ in pairs]
        if len(set(names)) != len(names):
            raise ValueError(f"block {name}: repeated field in {names}")
        if any(size < 0 for _, size in pairs):
            raise ValueError(f"block {name}: a field of negative size")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "fields", pairs)

    @property
    def size(self) -> int:
        return sum(size for _, size in self.fields)

    @property
    def field_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.fields)

    def offset(self, field_name: str) -> int:
        """Column of ``field_name`` within the block."""
        at = 0
        for name, size in self.fields:
            if name == field_name:
                return at
            at += size
        raise KeyError(f"block {self.name} has no field {field_name!r} ({self.field_names})")

    def width(self, field_name: str) -> int:
        return dict(self.fields)[field_name]

    def encode(self, values: Mapping[str, object]) -> np.ndarray:
        """The block's numbers from ``{field: value}`` (every field, nothing else); a field of
        size k takes k numbers."""
        unknown = set(values) - set(self.field_names)
        missing = [name for name in self.field_names if name not in values]
        if unknown or missing:
            raise ValueError(
                f"block {self.name}: unknown fields {sorted(unknown)}, missing {missing}"
            )
        out = np.zeros(self.size)
        at = 0
        for name, size in self.fields:
            value = np.atleast_1d(np.asarray(values[name], dtype=np.float64))
            if value.shape != (size,):
                raise ValueError(f"block {self.name}.{name}: {value.shape}, expected ({size},)")
            out[at : at + size] = value
            at += size
        return out

    def decode(self, numbers) -> dict[str, float | np.ndarray]:
        """``{field: value}`` from the block's numbers (floats for one-number fields)."""
        numbers = np.asarray(numbers, dtype=np.float64)
        if numbers.shape[-1] != self.size:
            raise ValueError(
                f"block {self.name}: {numbers.shape[-1]} numbers, expected {self.size}"
            )
        out: dict[str, float | np.ndarray] = {}
        at = 0
        for name, size in self.fields:
            part = numbers[..., at : at + size]
            out[name] = float(part[0]) if size == 1 and numbers.ndim == 1 else part
            if size == 1 and numbers.ndim > 1:
                out[name] = part[..., 0]
            at += size
        return out

    def labels(self) -> tuple[str, ...]:
        """One label per number: ``block.field`` or ``block.field[i]``."""
        return tuple(
            f"{self.name}.{name}" if size == 1 else f"{self.name}.{name}[{i}]"
            for name, size in self.fields
            for i in range(size)
        )


@dataclass
class Layout:
    """Blocks placed one after the other in a parameter row."""

    blocks: list[Block] = field(default_factory=list)
    starts: dict[str, int] = field(default_factory=dict)
    width: int = 0

    def __post_init__(self) -> None:
        given, self.blocks, self.starts, self.width = list(self.blocks), [], {}, 0
        for block in given:
            self.add(block)

    def add(self, block: Block) -> int:
        """Place ``block`` after the others; returns its first column."""
        if block.name in self.starts:
            raise ValueError(f"layout: two blocks named {block.name}")
        self.blocks.append(block)
        self.starts[block.name] = self.width
        self.width += block.size
        return self.starts[block.name]

    def block(self, name: str | Block) -> Block:
        key = name.name if isinstance(name, Block) else name
        for block in self.blocks:
            if block.name == key:
                return block
        raise KeyError(f"layout has no block {key!r} ({list(self.starts)})")

    def __contains__(self, name: str | Block) -> bool:
        return (name.name if isinstance(name, Block) else name) in self.starts

    def at(self, block: str | Block, field_name: str | None = None) -> int:
        """Column of ``block.field_name`` in the row (of the block's first number without a
        field): a Python int, a compile-time constant for the ``ti.func`` that reads it."""
        found = self.block(block)
        start = self.starts[found.name]
        return start if field_name is None else start + found.offset(field_name)

    def columns(self, block: str | Block, field_name: str | None = None) -> slice:
        """The row's columns of a block (or of one field of it)."""
        found = self.block(block)
        start = self.at(found, field_name)
        size = found.size if field_name is None else found.width(field_name)
        return slice(start, start + size)

    def row(self, values: Mapping[str, Mapping[str, object] | Sequence[float] | np.ndarray]):
        """One row from ``{block name: {field: value}}`` (or the block's numbers as an array),
        every block given."""
        missing = [name for name in self.starts if name not in values]
        unknown = sorted(set(values) - set(self.starts))
        if missing or unknown:
            raise ValueError(f"layout: unknown blocks {unknown}, missing {missing}")
        row = np.zeros(self.width)
        for block in self.blocks:
            given = values[block.name]
            if isinstance(given, Mapping):
                numbers = block.encode(given)
            else:
                numbers = np.atleast_1d(np.asarray(given, dtype=np.float64))
                if numbers.shape != (block.size,):
                    raise ValueError(
                        f"block {block.name}: {numbers.shape}, expected ({block.size},)"
                    )
            row[self.columns(block)] = numbers
        return row

    def labels(self) -> tuple[str, ...]:
        return tuple(label for block in self.blocks for label in block.labels())
