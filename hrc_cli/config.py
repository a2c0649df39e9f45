"""Configuration, declared once: profile tables, typed settings and the one loader.

Each setting is a dataclass field declared with :func:`setting` (key, default, unit, bounds, help).
A class that derives from :class:`Settings` with ``table="..."`` is registered as a reader of that
profile table; its ``from_profile(profile)`` reads and validates every declared field through
:class:`Section`, whose errors name the file and the key. :func:`check_profile` rejects unknown
tables and keys (with the closest known name); tables whose keys depend on data (a scenario
``kind``) are registered with :func:`free_form` instead, with the reason.

``python -m hrc_cli.config`` prints the reference of every key (``docs/profiles.md``).
This module sits at the bottom of the stack: it imports nothing from ``hrc_cli`` but ``errors``.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_cli.errors import ProfileError

_MISSING: Any = object()
REQUIRED = _MISSING  # the default of a setting without one
META = "hrc_setting"

#: the modules that declare settings; :func:`check_profile` imports them so the registry is complete
#: before a profile is checked (a test keeps this list equal to the classes that derive ``Settings``)
DECLARED_IN = (
    "hrc_cli.motion.dmp_params",
    "hrc_cli.motion.stitch",
    "hrc_cli.learn.stiffness",
    "hrc_cli.learn.learner",
    "hrc_cli.intent.kalman",
    "hrc_cli.intent.impulse",
    "hrc_cli.intent.pulse_level",
    "hrc_cli.intent.pulse_template",
    "hrc_cli.intent.lstm.train",
    "hrc_cli.intent.lstm.handnet_train",
    "hrc_cli.control.payload",
    "hrc_cli.control.admittance",
    "hrc_cli.drivers.base",
    "hrc_cli.drivers.ur",
    "hrc_cli.drivers.devcheck",
    "hrc_cli.drivers.ft",
    "hrc_cli.drivers.sim.model",
    "hrc_cli.drivers.sim.arm",
    "hrc_cli.drivers.sim.ft_model",
    "hrc_cli.drivers.sim.operator",
    "hrc_cli.drivers.sim.population",
    "hrc_cli.drivers.sim.worker",
    "hrc_cli.drivers.sim.render",
    "hrc_cli.drivers.sim.scenarios",
    "hrc_cli.drivers.sim.scenario_intent",
    "hrc_cli.drivers.sim.scenario_rod",
    "hrc_cli.sessions.slots",
    "hrc_cli.sessions.impulse",
    "hrc_cli.sessions.learning",
    "hrc_cli.sessions.learning_control",
)


# --- profile tables --------------------------------------------------------------------------------


class Section:
    """Typed, validated access to one table of a profile (``[dmp]``, ``[robot]``, ...)."""

    def __init__(self, profile: Profile, name: str, data: Mapping[str, Any]) -> None:
        self.profile = profile
        self.name = name
        self.data = data

    def _where(self, key: str) -> str:
        return f"{self.profile.path}: [{self.name}].{key}"

    def error(self, key: str, message: str) -> ProfileError:
        return ProfileError(f"{self._where(key)}: {message}")

    def _get(self, key: str, default: Any) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.error(key, "missing")
        return default

    def has(self, key: str) -> bool:
        return key in self.data

    def float(
        self, key: str, default: Any = _MISSING, *, min: float | None = None, max: float | None = None
    ) -> float:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"expected a number, got {value!r}")
        value = float(value)
        if not np.isfinite(value):
            raise self.error(key, "must be finite")
        if min is not None and value < min:
            raise self.error(key, f"must be >= {min}, got {value}")
        if max is not None and value > max:
            raise self.error(key, f"must be <= {max}, got {value}")
        return value

    def int(self, key: str, default: Any = _MISSING, *, min: int | None = None, max: int | None = None) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {value!r}")
        if min is not None and value < min:
            raise self.error(key, f"must be >= {min}, got {value}")
        if max is not None and value > max:
            raise self.error(key, f"must be <= {max}, got {value}")
        return value

    def bool(self, key: str, default: Any = _MISSING) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def str(self, key: str, default: Any = _MISSING, *, choices: Sequence[str] | None = None) -> str:
        value = self._get(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def vector(self, key: str, size: int | None = None, default: Any = _MISSING) -> np.ndarray:
        value = self._get(key, default)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise self.error(key, f"expected a list of numbers, got {value!r}") from None
        if arr.ndim != 1 or (size is not None and arr.size != size):
            want = f"{size} numbers" if size is not None else "a flat list of numbers"
            raise self.error(key, f"expected {want}, got {value!r}")
        if not np.all(np.isfinite(arr)):
            raise self.error(key, "must be finite")
        return arr

    def section(self, key: str, *, required: bool = False) -> Section:
        value = self.data.get(key, _MISSING)
        if value is _MISSING:
            if required:
                raise self.error(key, "missing table")
            value = {}
        if not isinstance(value, Mapping):
            raise self.error(key, "expected a table")
        return Section(self.profile, f"{self.name}.{key}", value)

    def list(self, key: str, default: Any = _MISSING) -> list[Any]:
        value = self._get(key, default)
        if not isinstance(value, list):
            raise self.error(key, f"expected a list, got {value!r}")
        return value


class Profile:
    """A loaded profile: ``profile.section("dmp").float("alpha_z")``."""

    def __init__(self, path: Path, data: Mapping[str, Any]) -> None:
        self.path = path
        self.data = data

    @property
    def name(self) -> str:
        return self.path.stem

    def section(self, name: str, *, required: bool = False) -> Section:
        """The table ``name``; a dotted name (``intent.kalman``) is a sub-table."""
        head, _, rest = name.partition(".")
        value = self.data.get(head, _MISSING)
        if value is _MISSING:
            if required:
                raise ProfileError(f"{self.path}: missing table [{head}]")
            value = {}
        if not isinstance(value, Mapping):
            raise ProfileError(f"{self.path}: [{head}] must be a table")
        sec = Section(self, head, value)
        for part in rest.split(".") if rest else ():
            sec = sec.section(part, required=required)
        return sec

    def has(self, name: str) -> bool:
        return name in self.data


# --- declarations ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Spec:
    """What :func:`setting` declares about one field (the field's name is the key unless ``key``)."""

    unit: str = ""
    help: str = ""
    key: str | None = None
    min: float | None = None
    max: float | None = None
    above: float | None = None      # exclusive lower bound: ``> above``
    choices: tuple[str, ...] | None = None
    size: int | None = None         # vectors: the length (None: from the default; 0: any non-empty)
    ordered: bool = False           # vectors: non-decreasing (``[low, high]`` ranges)
    kind: str | None = None         # float int bool str vector array points box ints table (None: from the default)


def setting(default: Any = _MISSING, *, unit: str = "", help: str = "", key: str | None = None,
            min: float | None = None, max: float | None = None, above: float | None = None,
            choices: Sequence[str] | None = None, size: int | None = None, ordered: bool = False,
            kind: str | None = None, factory: Any = None) -> Any:
    """A dataclass field read from the profile: default, unit, bounds and a one-line help."""
    spec = Spec(unit=unit, help=help, key=key, min=min, max=max, above=above,
                choices=tuple(choices) if choices is not None else None, size=size, ordered=ordered, kind=kind)
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata={META: spec})
    return dataclasses.field(default=default, metadata={META: spec})


@dataclass(frozen=True)
class Declared:
    """One declared key, resolved: what the reader, the checker and the reference need."""

    table: str
    key: str
    name: str           # field name
    kind: str
    default: Any
    spec: Spec
    owner: type


#: table name -> the Settings classes reading it
TABLES: dict[str, list[type]] = {}
#: table name -> why its keys are not declared (read by code that depends on the data)
FREE_FORM: dict[str, str] = {}


def free_form(table: str, reason: str) -> None:
    """Mark ``table`` as holding free-form data: its keys are not checked (``reason`` says why)."""
    FREE_FORM[table] = reason


def _kind(spec: Spec, default: Any) -> str:
    if spec.kind is not None:
        return spec.kind
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "str"
    if isinstance(default, tuple):
        return "vector"
    raise TypeError(f"setting with default {default!r}: give kind=")


def declared(cls: type) -> Iterator[Declared]:
    """The declared keys of one Settings class, in field order."""
    for f in dataclasses.fields(cls):
        spec = f.metadata.get(META)
        if spec is None:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = _MISSING
        yield Declared(cls.table, spec.key or f.name, f.name, _kind(spec, default), default, spec, cls)


class Settings:
    """Mixin of a settings dataclass: ``class P(Settings, table="dmp")`` registers it for ``[dmp]``.

    ``P.from_profile(profile)`` reads every field declared with :func:`setting`; a subclass adds
    cross-field rules in :meth:`check` (raise ``section.error``) or a different construction in
    :meth:`build`.
    """

    table: ClassVar[str]

    def __init_subclass__(cls, table: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if table is not None:
            cls.table = table
            owners = TABLES.setdefault(table, [])
            owners[:] = [c for c in owners if c.__qualname__ != cls.__qualname__ or c.__module__ != cls.__module__]
            owners.append(cls)

    @classmethod
    def from_profile(cls, profile: Profile, **overrides: Any) -> Any:
        """Read and validate ``[table]`` of ``profile``; errors name the file and the key.

        ``overrides`` that are not None (command-line options) replace the values read.
        """
        return cls.from_section(profile.section(cls.table), **overrides)

    @classmethod
    def from_section(cls, section: Section, **overrides: Any) -> Any:
        values = {d.name: read(section, d) for d in declared(cls)}
        values.update({k: v for k, v in overrides.items() if v is not None})
        obj = cls.build(values, section)
        obj.check(section)
        return obj

    @classmethod
    def build(cls, values: dict[str, Any], section: Section) -> Any:
        return cls(**values)

    def check(self, section: Section) -> None:
        """Cross-field rules; raise ``section.error(key, message)``."""


def validate(obj: Any, *, skip: Sequence[str] = ()) -> None:
    """The declared bounds of a settings object built in code (not from a profile): ValueError naming the key."""
    for d in declared(type(obj)):
        if d.name in skip:
            continue
        value, sp = getattr(obj, d.name), d.spec
        if d.kind not in ("float", "int") or value is None:
            continue
        if sp.min is not None and value < sp.min:
            raise ValueError(f"{d.key} must be >= {sp.min:g}, got {value}")
        if sp.max is not None and value > sp.max:
            raise ValueError(f"{d.key} must be <= {sp.max:g}, got {value}")
        if sp.above is not None and value <= sp.above:
            raise ValueError(f"{d.key} must be > {sp.above:g}, got {value}")


def read(s: Section, d: Declared) -> Any:
    """One declared key from ``s`` (its default when absent), validated as declared."""
    sp, key, kind = d.spec, d.key, d.kind
    if kind == "table":
        return d.default.__class__.from_section(s.section(key))
    if not s.has(key) and d.default is _MISSING:
        raise s.error(key, "missing")
    if not s.has(key) and kind != "float":
        return d.default
    if kind == "float":
        if not s.has(key) and d.default is None:
            return None
        value = s.float(key, d.default, min=sp.min, max=sp.max)
    elif kind == "int":
        value = s.int(key, d.default, min=sp.min, max=sp.max)  # type: ignore[arg-type]
    elif kind == "bool":
        return s.bool(key, d.default)
    elif kind == "str":
        return s.str(key, d.default, choices=sp.choices)
    elif kind in ("vector", "array"):
        size = sp.size if sp.size is not None else len(d.default)
        arr = s.vector(key, size or None)
        if arr.size == 0:
            raise s.error(key, "expected a non-empty list of numbers")
        if sp.min is not None and np.any(arr < sp.min):
            raise s.error(key, f"must be >= {sp.min}")
        if sp.max is not None and np.any(arr > sp.max):
            raise s.error(key, f"must be <= {sp.max}")
        if sp.above is not None and np.any(arr <= sp.above):
            raise s.error(key, f"must be > {sp.above:g}")
        if sp.ordered and np.any(np.diff(arr) < 0):
            raise s.error(key, f"expected [low, high] with low <= high, got {arr.tolist()}")
        return arr if kind == "array" else tuple(float(x) for x in arr)
    elif kind == "points":
        try:
            arr = np.asarray(s.list(key), dtype=float)
        except (TypeError, ValueError):
            raise s.error(key, "expected a list of [x, y, z] positions") from None
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
            raise s.error(key, "expected a list of finite [x, y, z] positions")
        return tuple(tuple(float(x) for x in row) for row in arr)
    elif kind == "box":
        msg = "expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]"
        try:
            box = np.asarray(s.list(key), dtype=float)
        except (TypeError, ValueError):
            raise s.error(key, f"{msg} ({sp.unit})") from None
        if box.shape != (2, 3) or np.any(box[0] >= box[1]):
            raise s.error(key, f"{msg} with min < max ({sp.unit})")
        return box
    elif kind == "ints":
        raw = s.list(key)
        if not raw or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in raw):
            raise s.error(key, f"expected a list of positive integers, got {raw!r}")
        return tuple(raw)
    else:
        raise TypeError(f"[{d.table}].{key}: unknown kind {kind!r}")
    if sp.above is not None and value <= sp.above:
        raise s.error(key, f"must be > {sp.above:g}, got {value}")
    return value


# --- strict checking -------------------------------------------------------------------------------


def load_declarations() -> None:
    """Import every module that declares settings (idempotent)."""
    for name in DECLARED_IN:
        importlib.import_module(name)


def keys_of(table: str) -> dict[str, Declared]:
    """Every declared key of ``table`` over all its readers (each key is declared by one of them)."""
    out: dict[str, Declared] = {}
    for cls in owners(table):
        for d in declared(cls):
            out.setdefault(d.key, d)
    return out


def owners(table: str) -> list[type]:
    """The Settings classes reading ``table``, in a fixed order (not the order they were imported)."""
    return sorted(TABLES.get(table, []), key=lambda c: (c.__module__, c.__qualname__))


def _suggest(word: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def check_profile(profile: Profile) -> None:
    """Unknown tables and keys are errors naming the file and key, with the closest known name."""
    load_declarations()
    tables = set(TABLES) | set(FREE_FORM)
    top = sorted({t.split(".")[0] for t in tables})
    for name, value in profile.data.items():
        if not isinstance(value, Mapping) and name not in tables:
            raise ProfileError(f"{profile.path}: {name}: unknown key (a profile holds tables and 'extends')")
        if name not in tables:
            raise ProfileError(f"{profile.path}: [{name}]: unknown table{_suggest(name, top)}")
        if not isinstance(value, Mapping):
            raise ProfileError(f"{profile.path}: [{name}] must be a table")
        _check_table(profile, name, value, tables)


def _check_table(profile: Profile, table: str, data: Mapping[str, Any], tables: set[str]) -> None:
    if table in FREE_FORM:
        return
    keys = keys_of(table)
    subs = {t[len(table) + 1:] for t in tables if t.startswith(table + ".") and "." not in t[len(table) + 1:]}
    for key, value in data.items():
        if key in subs and isinstance(value, Mapping):
            _check_table(profile, f"{table}.{key}", value, tables)
        elif key not in keys or keys[key].kind == "table":
            known = sorted(set(keys) | subs)
            raise ProfileError(f"{profile.path}: [{table}].{key}: unknown key{_suggest(key, known)}")


# --- effective configuration and reference ---------------------------------------------------------


def plain(value: Any) -> Any:
    """A declared value as TOML-like data (lists, not arrays or tuples)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def effective(profile: Profile) -> list[dict[str, Any]]:
    """Every declared key with its value in ``profile`` and where it comes from (``file`` / ``default``).

    The values are read through the declarations, so they are validated as the commands read them.
    """
    load_declarations()
    rows: list[dict[str, Any]] = []
    for table in sorted(TABLES):
        sec = profile.section(table)
        for key, d in keys_of(table).items():
            if d.kind == "table":
                continue
            value = read(sec, d)
            rows.append({"table": table, "key": key, "value": plain(value), "unit": d.spec.unit,
                         "source": "file" if sec.has(key) else "default"})
    for table in sorted(FREE_FORM):
        sec = profile.section(table)
        for key, value in sec.data.items():
            rows.append({"table": table, "key": key, "value": plain(value), "unit": "", "source": "file (free-form)"})
    return rows


def _fmt(value: Any) -> str:
    if value is _MISSING:
        return "required"
    if value is None:
        return "unset"
    return repr(plain(value)).replace("'", '"')


def _bounds(sp: Spec) -> str:
    parts = []
    if sp.above is not None:
        parts.append(f"> {sp.above:g}")
    if sp.min is not None:
        parts.append(f">= {sp.min:g}")
    if sp.max is not None:
        parts.append(f"<= {sp.max:g}")
    if sp.choices:
        parts.append(" \\| ".join(sp.choices))
    if sp.ordered:
        parts.append("low <= high")
    return ", ".join(parts)


def reference() -> str:
    """``docs/profiles.md``: every declared key as a Markdown table, generated from the declarations."""
    load_declarations()
    out = [
        "# Profile reference",
        "",
        "Generated by `python -m hrc_cli.config > docs/profiles.md` from the declarations (`setting(...)`",
        "fields of the `Settings` classes); `tests/test_config.py` fails when this file is out of date.",
        "Unknown tables and keys are errors (exit 2) that name the file and key and suggest the closest name.",
        "`hrc profile show --profile NAME` prints a profile's effective values and where each comes from.",
        "",
    ]
    for table in sorted(TABLES):
        readers = ", ".join(f"`{c.__module__}.{c.__qualname__}`" for c in owners(table))
        out += [f"## [{table}]", "", f"Read by {readers}.", "",
                "| key | type | default | unit | bounds | help |", "|---|---|---|---|---|---|"]
        for key, d in keys_of(table).items():
            if d.kind == "table":
                continue
            cells = (f"`{key}`", d.kind, f"`{_fmt(d.default)}`", d.spec.unit, _bounds(d.spec), d.spec.help)
            out.append("| " + " | ".join(c.replace("|", "\\|") if i != 4 else c for i, c in enumerate(cells)) + " |")
        out.append("")
    if FREE_FORM:
        out += ["## Free-form tables", "", "Their keys are not checked on load; the reader named validates what it uses.", ""]
        for table in sorted(FREE_FORM):
            out.append(f"- `[{table}]`: {FREE_FORM[table]}")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":  # run as a script this file is ``__main__``: use the registry of the package's module
    from hrc_cli.config import reference as _reference

    print(_reference(), end="")
