"""Resolved data types and their values, public (defined in `_types.py`; the language's
types are docs/language.md §2): the type classes (`Type` is their union), the predefined
scalars, the limits of INTEGER and STRING, and the functions other packages use on them
(defaults, coercion of document values, leaf paths of structured types, formatting,
`compatible`: whether a value of one type may be connected to another).

    from blocks import types as ty
    ty.default_value(ty.ArrayType(None, 3, ty.REAL))   # [0.0, 0.0, 0.0]

Parsing and resolving type expressions stay behind `Context` (`blocks`).
"""

from ._types import (
    BOOLEAN,
    CHAR,
    INT_MAX,
    INT_MIN,
    INTEGER,
    PREDEFINED,
    REAL,
    STRING,
    STRING_CAPACITY,
    ArrayType,
    EnumType,
    FieldSpec,
    RecordType,
    RedefinedType,
    ScalarType,
    SubrangeType,
    Type,
    Value,
    base_of,
    coerce_value,
    compatible,
    default_value,
    field_type,
    format_real,
    format_type,
    format_value,
    is_open,
    leaf_paths,
    redefine,
    subpath_type,
)

__all__ = [
    "BOOLEAN",
    "CHAR",
    "INTEGER",
    "INT_MAX",
    "INT_MIN",
    "PREDEFINED",
    "REAL",
    "STRING",
    "STRING_CAPACITY",
    "ArrayType",
    "EnumType",
    "FieldSpec",
    "RecordType",
    "RedefinedType",
    "ScalarType",
    "SubrangeType",
    "Type",
    "Value",
    "base_of",
    "coerce_value",
    "compatible",
    "default_value",
    "field_type",
    "format_real",
    "format_type",
    "format_value",
    "is_open",
    "leaf_paths",
    "redefine",
    "subpath_type",
]
