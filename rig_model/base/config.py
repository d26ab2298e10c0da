"""The strict config model: TOML files validated into pydantic models, one clear message per error.

Every model derives from :class:`StrictModel` and forbids unknown keys. Loading problems (missing
file, TOML syntax, unknown key, wrong type, value out of range) raise one :class:`ConfigError`
whose message names the file, the dotted key and what is allowed, for example::

    data/vehicles/bad.toml: [wheelset.mass] Input should be greater than 0 (got -3.0)
"""

from __future__ import annotations

import tomllib
import types
import typing
from importlib.resources import files
from pathlib import Path
from typing import Annotated, Any, TypeVar, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)


def _shipped_data_dir() -> Path:
    """The folder of the package ``rollerrig.data`` (the repository's ``data/``, installed as
    package data by the wheel and mapped by an editable install; ``pyproject.toml``)."""
    folder = files("rollerrig.data")
    if not isinstance(folder, Path):
        raise RuntimeError(f"rollerrig.data is not a folder on disk ({folder!r}): install rollerrig unzipped")
    return folder.resolve()


#: The shipped data files (vehicles, rigs, profiles, scenarios, sweeps, contact tables): the one
#: place that decides where they are.
DATA_DIR = _shipped_data_dir()

PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegativeFloat = Annotated[float, Field(ge=0.0)]


class ConfigError(ValueError):
    """A configuration file could not be loaded; the message names file, key and the rule."""


NONE_TEXT = "none"
"""What a TOML file or a ``--set`` override writes for None (TOML has no null) at a key whose
type admits None, e.g. ``bandwidth_hz = "none"`` (an infinite bandwidth)."""


class StrictModel(BaseModel):
    """Base of every config section: unknown keys are errors, assignments are re-validated,
    :data:`NONE_TEXT` is None at a key that admits None, and a scalar of the wrong kind is an
    error (:func:`_wrong_kind`: ``mu = "0.05"``, ``enabled = "no"``, ``initial_omega = true``),
    where pydantic would convert it without a word."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    @model_validator(mode="before")
    @classmethod
    def _none_from_text(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        fields = cls.model_fields
        nones = [
            k
            for k, v in data.items()
            if v == NONE_TEXT and k in fields and _admits_none(fields[k].annotation)
        ]
        return {**data, **dict.fromkeys(nones)} if nones else data

    @field_validator("*", mode="before")
    @classmethod
    def _of_its_kind(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        wrong = None if field is None else _wrong_kind(field.annotation, value)
        if wrong:
            raise ValueError(wrong)  # the message adds "(got <value>)"
        return value


def _scalar_kinds(annotation: Any) -> set[type]:
    """The scalar types a field admits (``bool``, ``int``, ``float``, ``str``; a ``Literal`` its
    values' types, a path ``str``), or ``{object}`` when it admits something else too (a table,
    an array): then the value is left to pydantic."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _scalar_kinds(typing.get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        return set().union(*(_scalar_kinds(a) for a in typing.get_args(annotation) if a is not type(None)))
    if origin is typing.Literal:
        return {type(v) for v in typing.get_args(annotation)}
    if annotation in (bool, int, float, str):
        return {annotation}
    if annotation is Path:
        return {str}
    return {object}


def _wrong_kind(annotation: Any, value: Any) -> str | None:
    """Why ``value`` is of the wrong kind for a field of ``annotation`` (None: it is not, or it is
    for pydantic to judge): text or a boolean for a number, text or a number for a boolean."""
    kinds = _scalar_kinds(annotation)
    if object in kinds:
        return None
    numbers = bool(kinds & {int, float})
    expected = "a number" if numbers and bool not in kinds else ("true or false" if kinds == {bool} else None)
    if expected is None:
        return None
    if isinstance(value, bool):
        return None if bool in kinds else f"expected {expected}, got a boolean"
    if isinstance(value, str) and str not in kinds:
        return f"expected {expected}, got text" + (" (write it without quotes)" if numbers else "")
    if isinstance(value, int | float) and not numbers:
        return f"expected {expected}, got a number"
    return None


def _admits_none(annotation: Any) -> bool:
    """Whether a field's type is a union with None (``float | None``, ``Annotated[...] | None``)."""
    if typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    return typing.get_origin(annotation) in (Union, types.UnionType) and type(None) in typing.get_args(
        annotation
    )


T = TypeVar("T", bound=BaseModel)


def _tagged_members(annotation: Any) -> dict[str, Any]:
    """The members of a tagged union (``Annotated[M, Tag("t")] | ...``) by tag; {} otherwise."""
    if typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) not in (Union, types.UnionType):
        return {}
    members = {}
    for arg in typing.get_args(annotation):
        if typing.get_origin(arg) is Annotated:
            base, *metadata = typing.get_args(arg)
            members.update({m.tag: base for m in metadata if isinstance(m, Tag)})
    return members


def _resolve(model: type[BaseModel], loc: tuple[Any, ...]) -> tuple[tuple[Any, ...], Any]:
    """The dotted key a user wrote for pydantic's ``loc`` (without the tags pydantic inserts
    for a tagged union, e.g. ``hil.filter.synchronous.x`` -> ``hil.filter.x``) and the type at
    its end (None where the path leaves the models)."""
    current: Any = model
    shown = []
    for part in loc:
        tagged = _tagged_members(current)
        if part in tagged:
            current = tagged[part]
            continue
        shown.append(part)
        is_model = isinstance(current, type) and issubclass(current, BaseModel)
        field = current.model_fields.get(part) if is_model else None
        current = field.annotation if field is not None else None
    return tuple(shown), current


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Field names allowed at ``loc`` (the parent of an unknown key), or None if unknown."""
    _, current = _resolve(model, loc)
    if isinstance(current, type) and issubclass(current, BaseModel):
        return sorted(current.model_fields)
    return None


def format_validation_error(source: str, model: type[BaseModel], err: ValidationError) -> str:
    """One readable message for all problems of ``err``, each naming the dotted key."""
    lines = []
    for e in err.errors():
        loc = tuple(e["loc"])
        key = ".".join(str(p) for p in _resolve(model, loc)[0]) or "<top level>"
        if e["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, loc[:-1])
            hint = f"; allowed keys here: {', '.join(allowed)}" if allowed else ""
            lines.append(f"{source}: [{key}] unknown key{hint}")
        else:
            got = e.get("input")
            got_txt = "" if isinstance(got, dict) else f" (got {got!r})"
            lines.append(f"{source}: [{key}] {e['msg']}{got_txt}")
    return "\n".join(lines)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning a missing file or a syntax error into :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: file not found")
    try:
        text = path.read_bytes().removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark (Windows editors)
        return tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax error: {exc}") from exc


def validate_dict(data: dict[str, Any], model: type[T], source: str) -> T:
    """Validate ``data`` into ``model``; errors become one :class:`ConfigError` naming ``source``."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, model, exc)) from None


def load_toml(path: str | Path, model: type[T]) -> T:
    """Read and validate a TOML file into ``model``."""
    return validate_dict(read_toml(path), model, str(path))


def shipped_name(name: str | Path) -> Path:
    """The shipped-data name a relative reference stands for: ``name`` without its leading
    ``..`` and ``.`` parts (``../vehicles/manchester_wagon.toml`` -> ``vehicles/manchester_wagon.toml``,
    how ``rollerrig init`` copies refer to each other)."""
    parts = Path(name).parts
    while parts and parts[0] in ("..", "."):
        parts = parts[1:]
    return Path(*parts) if parts else Path(name)


def resolve_data_path(name: str | Path, base: Path | None = None) -> Path:
    """A data file path: absolute as given, else relative to ``base`` if it exists there, else
    the shipped file of that name ``DATA_DIR / shipped_name(name)`` (which may not exist)."""
    p = Path(name)
    if p.is_absolute():
        return p
    if base is not None and (base / p).exists():
        return base / p
    return DATA_DIR / shipped_name(p)


def resolve_reference(name: str, naming_file: Path, key: str) -> Path:
    """The file that ``naming_file`` refers to by ``name`` at ``key`` (a vehicle or rig of a
    scenario, the profile of a vehicle or rig): absolute as given, else relative to the folder of
    ``naming_file``, else the shipped data file; :class:`ConfigError` naming the file, the key
    and the places looked in when none exists."""
    base = naming_file.parent
    path = resolve_data_path(name, base)
    if not path.is_file():
        shipped = DATA_DIR / shipped_name(name)
        looked = str(path) if Path(name).is_absolute() else f"{base / name} and {shipped}"
        raise ConfigError(f"{naming_file}: [{key}] {name!r}: file not found (looked in {looked})")
    return path.resolve()


def portable_reference(path: Path) -> str:
    """How a written config names ``path``: the shipped name (``profiles/uic60_true.prr``) of a
    file in :data:`DATA_DIR`, which resolves in any installation, else the absolute path."""
    path = path.resolve()
    return path.relative_to(DATA_DIR).as_posix() if path.is_relative_to(DATA_DIR) else str(path)
