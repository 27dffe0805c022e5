"""Environment state as plain data: what a training checkpoint stores instead of a pickle.

A checkpoint must let ``python -m rl.train --resume`` continue bit for bit, yet loading it must
never run code from the file (``torch.load(..., weights_only=True)`` reads only tensors and
plain Python values). :func:`capture` therefore turns an environment (any object graph) into a
tree of ``None``, bools, numbers, strings, bytes, lists and dicts, and :func:`restore` writes
such a tree back into a *fresh* environment built by the same code from the same settings:

- **data** is stored: NumPy arrays (as dtype, shape and bytes; numeric and bool dtypes only),
  structured arrays of such fields (as the fields' names, dtypes and shapes and their bytes
  one field after the other; the layout is NumPy's for those fields, packed or aligned; not
  as a view of another array),
  NumPy scalars and dtypes, Python scalars and strings, tuples, lists and dicts of data,
  :class:`numpy.random.Generator` (its bit generator's state), the allow-listed records
  :class:`arm.Anthropometry`, :class:`arm.Segment`, :class:`arm.population.PopulationSpec` and
  its :class:`~arm.population.Draw`, :class:`rl.Zone`, :class:`rl.Schedule`,
  :class:`threecc.Params` and :class:`threecc.State` (as their fields, rebuilt by their own
  constructors, so their checks run on the file's values) and gymnasium's ``AutoresetMode``;
- :class:`arm.Arm` is stored as what builds it (anthropometry, damping, armature, joint
  limits; ``Arm.__reduce__``) and built anew; :class:`arm.ArmBatch` as its arms and tables;
- **objects** of the allow-listed kinds (gymnasium environments, wrappers, vector environments
  and spaces, and :class:`rl._core.PointingCore`) are stored as their attributes and restored
  into the object at the same place of the fresh environment, which must be of the same class;
- **code and configuration** (functions, classes, gymnasium's ``EnvSpec``) is not stored: the
  fresh environment's own is kept.

Anything else raises :class:`ValueError` naming the attribute, so a new attribute of an
unknown kind fails a test instead of being silently dropped. Objects shared between attributes
stay shared after :func:`restore`, and an array view stays a view of the same array (its
offset and strides are checked against the array's memory when restored). Classes that
define ``__getstate__``/``__setstate__`` are captured and restored through them.

Examples
--------
>>> import numpy as np
>>> from rl import PointingVectorEnv
>>> envs = PointingVectorEnv(2)
>>> _ = envs.reset(seed=0)
>>> tree = capture(envs)
>>> fresh = restore(tree, PointingVectorEnv(2))
>>> a = envs.step(np.zeros((2, 4)))[0]
>>> b = fresh.step(np.zeros((2, 4)))[0]
>>> bool(np.array_equal(a, b))
True
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import types
from typing import Any

import gymnasium as gym
import numpy as np

import arm
import threecc
from rl._core import PointingCore
from rl._task import Schedule, Zone

__all__ = ["FORMAT", "capture", "restore"]

FORMAT = "rl.snapshot/1"


def _name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


#: Frozen dataclasses and named tuples stored as their fields.
_RECORDS: dict[str, type] = {
    "arm.Anthropometry": arm.Anthropometry,
    "arm.Segment": arm.Segment,
    "arm.population.Draw": arm.population.Draw,
    "arm.population.PopulationSpec": arm.population.PopulationSpec,
    "rl.Zone": Zone,
    "rl.Schedule": Schedule,
    "threecc.Params": threecc.Params,
    "threecc.State": threecc.State,
}
_ENUMS: dict[str, type[enum.Enum]] = {"gymnasium.AutoresetMode": gym.vector.AutoresetMode}
_BIT_GENERATORS: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        np.random.PCG64,
        np.random.PCG64DXSM,
        np.random.MT19937,
        np.random.Philox,
        np.random.SFC64,
    )
}
#: Objects restored into their counterpart of the fresh environment.
_OBJECTS = (gym.Env, gym.vector.VectorEnv, gym.vector.VectorWrapper, gym.Space, PointingCore)
#: Objects with no counterpart in a fresh environment, rebuilt from their stored attributes.
_NEW_OBJECTS: dict[str, type] = {_name(cls): cls for cls in (arm.ArmBatch,)}
#: Code and configuration: the fresh environment's own is kept.
_FROM_FRESH = (
    types.FunctionType,
    types.BuiltinFunctionType,
    types.MethodType,
    functools.partial,
    type,
    gym.envs.registration.EnvSpec,
)
#: Array kinds stored as bytes: bool, signed and unsigned integers, floats, complex.
_ARRAY_KINDS = "biufc"


def _structured_dtype(fields: list[dict[str, Any]], aligned: bool) -> np.dtype:
    """The structured dtype of `fields` (checked names, plain dtypes and shapes)."""
    return np.dtype(
        [(f["name"], np.dtype(f["dtype"]), tuple(f["shape"])) for f in fields], align=aligned
    )


def _record_name(value: Any) -> str | None:
    for name, cls in _RECORDS.items():
        if type(value) is cls:
            return name
    return None


def _custom_state(obj: Any) -> bool:
    return type(obj).__getstate__ is not object.__getstate__


# ----------------------------------------------------------------------------------------------
# Capture
# ----------------------------------------------------------------------------------------------
def capture(obj: Any) -> dict[str, Any]:
    """The state of `obj` (an environment, or any allow-listed value) as plain data.

    Parameters
    ----------
    obj : object
        Typically a vector environment (:class:`rl.PointingVectorEnv`, a gymnasium
        ``SyncVectorEnv``, ...).

    Returns
    -------
    dict
        ``{"format": FORMAT, "root": tree}``: only ``None``, bool, int, float, str, bytes, list
        and dict, which ``torch.save`` writes and ``torch.load(weights_only=True)`` reads.

    Raises
    ------
    ValueError
        If the graph holds a value of a kind that is not allow-listed (the message names the
        attribute), or an array that is a view of another.
    """
    return {"format": FORMAT, "root": _Capture().node(obj, "root")}


class _Capture:
    def __init__(self) -> None:
        self.ids: dict[int, int] = {}
        self.keep: list[Any] = []  # holds the captured objects so that their ids stay unique

    def _memo(self, value: Any) -> tuple[int, bool]:
        key = id(value)
        if key in self.ids:
            return self.ids[key], True
        self.ids[key] = len(self.ids)
        self.keep.append(value)
        return self.ids[key], False

    def node(self, value: Any, where: str) -> Any:
        if value is None or type(value) in (bool, int, float, str):
            return value
        if isinstance(value, _FROM_FRESH):
            return {"kind": "fresh", "type": type(value).__qualname__}
        if isinstance(value, np.generic):
            return self._scalar(value, where)
        if isinstance(value, np.dtype):
            return {"kind": "dtype", "str": self._dtype(value, where)}
        if isinstance(value, enum.Enum):
            for name, cls in _ENUMS.items():
                if type(value) is cls:
                    return {"kind": "enum", "type": name, "value": value.value}
            raise ValueError(f"{where}: enum {_name(type(value))} is not allow-listed")
        if type(value) is tuple:
            return {"kind": "tuple", "items": self._items(value, where)}
        ident, seen = self._memo(value)
        if seen:
            return {"kind": "ref", "id": ident}
        record = _record_name(value)
        if record is not None:
            return self._record(ident, record, value, where)
        if isinstance(value, np.ndarray):
            return self._array(ident, value, where)
        if type(value) is list:
            return {"kind": "list", "id": ident, "items": self._items(value, where)}
        if type(value) is dict:
            keys = list(value)
            for key in keys:
                if not (key is None or type(key) in (bool, int, float, str)):
                    raise ValueError(f"{where}: dict key {key!r} is not a plain value")
            values = [self.node(value[k], f"{where}[{k!r}]") for k in keys]
            return {"kind": "dict", "id": ident, "keys": keys, "values": values}
        if isinstance(value, np.random.Generator):
            return self._generator(ident, value, where)
        if type(value) is arm.Arm:
            return self._arm(ident, value, where)
        if isinstance(value, _OBJECTS) or type(value) in _NEW_OBJECTS.values():
            return self._object(ident, value, where)
        raise ValueError(
            f"{where}: a {_name(type(value))} cannot be saved as data; only arrays, numbers, "
            "strings, lists, dicts and the allow-listed types of rl.snapshot can (add the type "
            "there, or keep it out of the environment's attributes)"
        )

    def _items(self, items: Any, where: str) -> list[Any]:
        return [self.node(x, f"{where}[{i}]") for i, x in enumerate(items)]

    @staticmethod
    def _dtype(dtype: np.dtype, where: str) -> str:
        if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.subdtype:
            raise ValueError(f"{where}: dtype {dtype} is not a plain numeric or bool dtype")
        return dtype.str

    def _scalar(self, value: np.generic, where: str) -> dict[str, Any]:
        return {
            "kind": "scalar",
            "dtype": self._dtype(value.dtype, where),
            "data": np.asarray(value).tobytes(),
        }

    def _array(self, ident: int, value: np.ndarray, where: str) -> dict[str, Any]:
        if value.dtype.names is not None:
            return self._structured(ident, value, where)
        base = value.base
        owner = isinstance(base, np.ndarray) and base.base is None
        if owner and (base.flags.c_contiguous or base.flags.f_contiguous):
            # A view stays a view of the same (shared) array: dtype, shape, strides and its
            # byte offset into the owner, checked by NumPy against the owner's size on restore.
            offset = value.__array_interface__["data"][0] - base.__array_interface__["data"][0]
            return {
                "kind": "view",
                "id": ident,
                "base": self.node(base, f"{where}.base"),
                "dtype": self._dtype(value.dtype, where),
                "shape": list(value.shape),
                "strides": list(value.strides),
                "offset": int(offset),
                "writeable": bool(value.flags.writeable),
            }
        fortran = value.flags.f_contiguous and not value.flags.c_contiguous
        return {
            "kind": "ndarray",
            "id": ident,
            "dtype": self._dtype(value.dtype, where),
            "shape": list(value.shape),
            "order": "F" if fortran else "C",
            "data": value.tobytes(order="F" if fortran else "C"),
            "writeable": bool(value.flags.writeable),
        }

    def _structured(self, ident: int, value: np.ndarray, where: str) -> dict[str, Any]:
        # Stored as data: each field's name, plain dtype and shape, and its bytes. Restored
        # with NumPy's own layout for those fields (so offsets are never read from a file).
        dtype = value.dtype
        if value.base is not None:
            raise ValueError(
                f"{where}: a structured array that is a view of another is not stored (keep "
                "the array itself, or a plain-dtype view of one of its fields)"
            )
        fields = []
        for name in dtype.names:
            field = dtype.fields[name]
            if len(field) != 2:
                raise ValueError(f"{where}: field {name!r} has a title (not stored)")
            base, shape = field[0].base, field[0].shape
            fields.append(
                {"name": name, "dtype": self._dtype(base, f"{where}.{name}"), "shape": list(shape)}
            )
        if _structured_dtype(fields, dtype.isalignedstruct) != dtype:
            raise ValueError(
                f"{where}: structured dtype {dtype} has a layout of its own (offsets or size); "
                "only NumPy's packed or aligned layout of its fields is stored"
            )
        return {
            "kind": "structured",
            "id": ident,
            "fields": fields,
            "aligned": dtype.isalignedstruct,
            "shape": list(value.shape),
            "data": [np.ascontiguousarray(value[name]).tobytes() for name in dtype.names],
            "writeable": bool(value.flags.writeable),
        }

    def _record(self, ident: int, name: str, value: Any, where: str) -> dict[str, Any]:
        if isinstance(value, tuple):  # a named tuple
            names = list(value._fields)
        else:
            names = [f.name for f in dataclasses.fields(value)]
        fields = {n: self.node(getattr(value, n), f"{where}.{n}") for n in names}
        return {"kind": "record", "id": ident, "type": name, "fields": fields}

    def _generator(self, ident: int, value: np.random.Generator, where: str) -> dict[str, Any]:
        bit_generator = type(value.bit_generator).__name__
        if _BIT_GENERATORS.get(bit_generator) is not type(value.bit_generator):
            raise ValueError(f"{where}: bit generator {bit_generator} is not allow-listed")
        state = self.node(value.bit_generator.state, f"{where}.bit_generator.state")
        return {"kind": "generator", "id": ident, "bit_generator": bit_generator, "state": state}

    def _arm(self, ident: int, value: arm.Arm, where: str) -> dict[str, Any]:
        build, args = value.__reduce__()
        if build is not arm.rebuild_arm:  # pragma: no cover - arm changed its pickling
            raise ValueError(f"{where}: arm.Arm no longer rebuilds with arm.rebuild_arm")
        return {"kind": "arm", "id": ident, "args": self._items(args, f"{where}.<build>")}

    def _object(self, ident: int, value: Any, where: str) -> dict[str, Any]:
        state = value.__getstate__() if _custom_state(value) else vars(value)
        if not isinstance(state, dict):
            raise ValueError(f"{where}: __getstate__ of {_name(type(value))} must give a dict")
        attributes = {}
        for key, item in state.items():
            if type(key) is not str:
                raise ValueError(f"{where}: attribute name {key!r} is not a string")
            attributes[key] = self.node(item, f"{where}.{key}")
        return {"kind": "object", "id": ident, "type": _name(type(value)), "state": attributes}


# ----------------------------------------------------------------------------------------------
# Restore
# ----------------------------------------------------------------------------------------------
_MISSING = object()


def restore(snapshot: Any, fresh: Any = None) -> Any:
    """Write a :func:`capture` into `fresh` (built the same way) and return the result.

    Parameters
    ----------
    snapshot : dict
        What :func:`capture` returned (as read from a file: it is checked, never trusted).
    fresh : object, optional
        A new object of the same construction (for an environment: built from the same
        settings, not reset). Its allow-listed objects receive the stored attributes; its code
        and configuration are kept. Not needed for a snapshot of plain data.

    Returns
    -------
    object
        `fresh` itself (with the stored state), or the rebuilt value.

    Raises
    ------
    ValueError
        If the snapshot is malformed, names a type that is not allow-listed, or does not fit
        `fresh` (another class at some attribute: settings or code have changed).
    """
    if not (isinstance(snapshot, dict) and snapshot.get("format") == FORMAT):
        raise ValueError(f"not an environment snapshot (expected format {FORMAT!r})")
    try:
        return _Restore().node(snapshot["root"], _MISSING if fresh is None else fresh, "root")
    except (KeyError, TypeError, IndexError, AttributeError) as error:
        raise ValueError(
            f"malformed environment snapshot: {type(error).__name__}: {error}"
        ) from None


class _Restore:
    def __init__(self) -> None:
        self.memo: dict[int, Any] = {}

    def _keep(self, node: dict, value: Any) -> Any:
        ident = node["id"]
        if type(ident) is not int or ident in self.memo:
            raise ValueError(f"malformed environment snapshot: bad or repeated id {ident!r}")
        self.memo[ident] = value
        return value

    def node(self, node: Any, fresh: Any, where: str) -> Any:
        if node is None or type(node) in (bool, int, float, str):
            return node
        if type(node) is not dict:
            raise ValueError(f"{where}: unexpected {type(node).__name__} in the snapshot")
        kind = node["kind"]
        method = getattr(self, f"_{kind}", None) if type(kind) is str else None
        if method is None:
            raise ValueError(f"{where}: unknown node kind {kind!r} in the snapshot")
        return method(node, fresh, where)

    def _ref(self, node: dict, fresh: Any, where: str) -> Any:
        if node["id"] not in self.memo:
            raise ValueError(f"{where}: reference to an object not restored yet")
        return self.memo[node["id"]]

    def _fresh(self, node: dict, fresh: Any, where: str) -> Any:
        if fresh is _MISSING or type(fresh).__qualname__ != node["type"]:
            raise ValueError(
                f"{where}: the fresh environment has no {node['type']} here to keep "
                "(it was built differently from the saved one)"
            )
        return fresh

    @staticmethod
    def _dtype_of(text: Any, where: str) -> np.dtype:
        if type(text) is not str:
            raise ValueError(f"{where}: dtype must be a string")
        try:
            dtype = np.dtype(text)
        except TypeError:
            raise ValueError(f"{where}: unknown dtype {text!r}") from None
        if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.subdtype:
            raise ValueError(f"{where}: dtype {text!r} is not a plain numeric or bool dtype")
        return dtype

    def _dtype(self, node: dict, fresh: Any, where: str) -> np.dtype:
        return self._dtype_of(node["str"], where)

    def _scalar(self, node: dict, fresh: Any, where: str) -> np.generic:
        dtype = self._dtype_of(node["dtype"], where)
        data = node["data"]
        if type(data) is not bytes or len(data) != dtype.itemsize:
            raise ValueError(f"{where}: a {dtype} scalar needs {dtype.itemsize} bytes")
        return np.frombuffer(data, dtype=dtype)[0]

    def _ndarray(self, node: dict, fresh: Any, where: str) -> np.ndarray:
        dtype = self._dtype_of(node["dtype"], where)
        shape = self._sizes(node["shape"], where, "shape")
        data, order = node["data"], node.get("order", "C")
        if order not in ("C", "F"):
            raise ValueError(f"{where}: array order must be 'C' or 'F', got {order!r}")
        size = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        if type(data) is not bytes or len(data) != size:
            raise ValueError(f"{where}: array of shape {tuple(shape)} {dtype} needs {size} bytes")
        array = np.frombuffer(data, dtype=dtype).reshape(shape, order=order).copy(order=order)
        array.flags.writeable = bool(node["writeable"])
        return self._keep(node, array)

    def _structured(self, node: dict, fresh: Any, where: str) -> np.ndarray:
        fields, aligned, data = node["fields"], node["aligned"], node["data"]
        if not (type(fields) is list and fields and all(type(f) is dict for f in fields)):
            raise ValueError(f"{where}: structured fields must be a non-empty list of dicts")
        if type(aligned) is not bool:
            raise ValueError(f"{where}: structured 'aligned' must be True or False")
        if not (type(data) is list and len(data) == len(fields)):
            raise ValueError(f"{where}: structured data must be a list of bytes, one per field")
        described = []
        for k, field in enumerate(fields):
            name = field["name"]
            if type(name) is not str or not name:
                raise ValueError(f"{where}: field {k}: names must be non-empty strings")
            dtype = self._dtype_of(field["dtype"], f"{where}.{name}")
            shape = self._sizes(field["shape"], f"{where}.{name}", "shape")
            described.append({"name": name, "dtype": dtype.str, "shape": shape})
        try:
            dtype = _structured_dtype(described, aligned)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: invalid structured dtype: {error}") from None
        if list(dtype.names) != [f["name"] for f in described]:
            raise ValueError(f"{where}: invalid structured field names")
        shape = self._sizes(node["shape"], where, "shape")
        count = math.prod(shape)
        # Every field's bytes are checked before anything is allocated.
        for name, chunk in zip(dtype.names, data, strict=True):
            size = count * dtype.fields[name][0].itemsize
            if type(chunk) is not bytes or len(chunk) != size:
                raise ValueError(
                    f"{where}.{name}: field of {count} records of {dtype.fields[name][0]} "
                    f"needs {size} bytes"
                )
        array = np.zeros(shape, dtype)
        for name, chunk in zip(dtype.names, data, strict=True):
            field = array[name]
            field[...] = np.frombuffer(chunk, dtype=field.dtype).reshape(field.shape)
        array.flags.writeable = bool(node["writeable"])
        return self._keep(node, array)

    def _view(self, node: dict, fresh: Any, where: str) -> np.ndarray:
        base = self.node(node["base"], _MISSING, f"{where}.base")
        if not isinstance(base, np.ndarray):
            raise ValueError(f"{where}: the base of a view must be an array")
        dtype = self._dtype_of(node["dtype"], where)
        shape = self._sizes(node["shape"], where, "shape")
        strides = node["strides"]
        if not (type(strides) is list and all(type(n) is int for n in strides)):
            raise ValueError(f"{where}: view strides must be a list of integers")
        if type(node["offset"]) is not int:
            raise ValueError(f"{where}: view offset must be an integer")
        try:
            # NumPy refuses a shape, strides and offset that reach outside the base's memory.
            view = np.ndarray(
                shape, dtype, buffer=base, offset=node["offset"], strides=tuple(strides)
            )
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: the view does not fit its base: {error}") from None
        if not node["writeable"] or not base.flags.writeable:
            view.flags.writeable = False
        return self._keep(node, view)

    @staticmethod
    def _sizes(value: Any, where: str, name: str) -> list[int]:
        if not (type(value) is list and all(type(n) is int and n >= 0 for n in value)):
            raise ValueError(f"{where}: array {name} must be a list of sizes, got {value!r}")
        return value

    def _tuple(self, node: dict, fresh: Any, where: str) -> tuple:
        return tuple(self._items(node["items"], fresh, where))

    def _list(self, node: dict, fresh: Any, where: str) -> list:
        out: list = self._keep(node, [])
        out.extend(self._items(node["items"], fresh, where))
        return out

    def _items(self, items: Any, fresh: Any, where: str) -> list:
        if type(items) is not list:
            raise ValueError(f"{where}: items must be a list")
        same = isinstance(fresh, list | tuple) and len(fresh) == len(items)
        return [
            self.node(x, fresh[i] if same else _MISSING, f"{where}[{i}]")
            for i, x in enumerate(items)
        ]

    def _dict(self, node: dict, fresh: Any, where: str) -> dict:
        keys, values = node["keys"], node["values"]
        if not (type(keys) is list and type(values) is list and len(keys) == len(values)):
            raise ValueError(f"{where}: dict keys and values must be lists of one length")
        out: dict = self._keep(node, {})
        for key, value in zip(keys, values, strict=True):
            if not (key is None or type(key) in (bool, int, float, str)):
                raise ValueError(f"{where}: dict key {key!r} is not a plain value")
            counterpart = fresh.get(key, _MISSING) if isinstance(fresh, dict) else _MISSING
            out[key] = self.node(value, counterpart, f"{where}[{key!r}]")
        return out

    def _enum(self, node: dict, fresh: Any, where: str) -> enum.Enum:
        cls = _ENUMS.get(node["type"])
        if cls is None:
            raise ValueError(f"{where}: enum {node['type']!r} is not allow-listed")
        try:
            return cls(node["value"])
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None

    def _record(self, node: dict, fresh: Any, where: str) -> Any:
        cls = _RECORDS.get(node["type"])
        if cls is None:
            raise ValueError(f"{where}: record type {node['type']!r} is not allow-listed")
        fields = node["fields"]
        if type(fields) is not dict:
            raise ValueError(f"{where}: record fields must be a dict")
        values = {k: self.node(v, _MISSING, f"{where}.{k}") for k, v in fields.items()}
        try:
            record = cls(**values)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: invalid {node['type']}: {error}") from None
        return self._keep(node, record)

    def _generator(self, node: dict, fresh: Any, where: str) -> np.random.Generator:
        cls = _BIT_GENERATORS.get(node["bit_generator"])
        if cls is None:
            raise ValueError(f"{where}: bit generator {node['bit_generator']!r} not allow-listed")
        bit_generator = cls()
        generator = self._keep(node, np.random.Generator(bit_generator))
        state = self.node(node["state"], _MISSING, f"{where}.bit_generator.state")
        try:
            bit_generator.state = state
        except (TypeError, ValueError, KeyError) as error:
            raise ValueError(f"{where}: invalid {cls.__name__} state: {error}") from None
        return generator

    def _arm(self, node: dict, fresh: Any, where: str) -> arm.Arm:
        args = self._items(node["args"], _MISSING, f"{where}.<build>")
        try:
            return self._keep(node, arm.rebuild_arm(*args))
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: cannot rebuild the arm: {error}") from None

    def _object(self, node: dict, fresh: Any, where: str) -> Any:
        name, saved = node["type"], node["state"]
        if type(saved) is not dict or not all(type(k) is str for k in saved):
            raise ValueError(f"{where}: object state must be a dict of attributes")
        if fresh is not _MISSING and fresh is not None and _name(type(fresh)) == name:
            target = fresh
            current = target.__getstate__() if _custom_state(target) else vars(target)
        elif name in _NEW_OBJECTS:
            cls = _NEW_OBJECTS[name]
            target, current = cls.__new__(cls), {}
        else:
            found = "nothing" if fresh is _MISSING or fresh is None else _name(type(fresh))
            raise ValueError(
                f"{where}: the snapshot holds a {name} where the fresh environment has {found} "
                "(it was built from other settings or by other code)"
            )
        self._keep(node, target)
        state = {
            k: self.node(v, current.get(k, _MISSING), f"{where}.{k}") for k, v in saved.items()
        }
        if hasattr(target, "__setstate__"):  # object itself has none: a class's own
            target.__setstate__(state)
        else:
            target.__dict__.clear()
            target.__dict__.update(state)
        return target
