"""The compiled parts of the device loop (``csrc/``: the plant loop, the iCPG rollout and its joint
references, the period's scoring, the estimator's checks, filters, torque and energy, the sensor readings),
loaded with ctypes from the extension ``exo_hri_bench._native`` that ``setup.py`` builds at install.

Each is the one implementation of its algorithm; the Python statements the tests hold them to live
in ``tests/oracle/``. The install builds the library (``setup.py``); importing the package without it
raises an ImportError that says so.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib.util
import os

import mujoco
import numpy as np

DOUBLES, INTS = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)


def _load() -> tuple[ctypes.CDLL | None, str | None]:
    spec = importlib.util.find_spec("exo_hri_bench._native")
    if spec is None or spec.origin is None:
        return None, "the C extension exo_hri_bench._native was not built (no C compiler at install?)"
    try:
        lib = ctypes.CDLL(spec.origin)
    except OSError as exc:
        return None, f"exo_hri_bench._native does not load: {exc}"
    lib.exo_struct_size.restype = ctypes.c_int
    lib.exo_struct_size.argtypes = [ctypes.c_char_p]
    lib.exo_struct_field.restype = ctypes.c_char_p
    lib.exo_struct_field.argtypes = [ctypes.c_char_p, ctypes.c_int, INTS, INTS, INTS, ctypes.POINTER(ctypes.c_char)]
    lib.exo_icpg_param_count.restype = ctypes.c_int
    lib.exo_icpg_rollout.restype = None
    lib.exo_icpg_rollout.argtypes = [DOUBLES, ctypes.c_int, INTS, INTS, DOUBLES, DOUBLES, ctypes.c_double, ctypes.c_int,
                                     DOUBLES, DOUBLES, DOUBLES, DOUBLES]
    lib.exo_score_block.restype = None
    lib.exo_score_block.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_double,
                                    ctypes.c_double]
    lib.exo_estimator_energy.restype = None
    lib.exo_estimator_energy.argtypes = [ctypes.c_void_p]  # structure("estimator")
    lib.exo_estimator_filter.restype = ctypes.c_int
    lib.exo_estimator_filter.argtypes = [ctypes.c_void_p]
    lib.exo_measure.restype = None
    lib.exo_measure.argtypes = [ctypes.c_int, ctypes.c_int, DOUBLES, DOUBLES, ctypes.c_double, ctypes.c_double, DOUBLES]
    lib.exo_icpg_block.restype = None
    lib.exo_icpg_block.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_int]  # structure("icpg")
    lib.exo_limit.restype = ctypes.c_int
    lib.exo_limit.argtypes = [ctypes.c_char_p]
    lib.exo_score_channel.restype = ctypes.c_char_p
    lib.exo_score_channel.argtypes = [ctypes.c_int]
    lib.exo_score_energy.restype = ctypes.c_char_p
    lib.exo_score_energy.argtypes = [ctypes.c_int]
    lib.exo_fourier_references.restype = None
    lib.exo_fourier_references.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, *[DOUBLES] * 6]
    return lib, None


LIB, WHY_NOT = _load()
if LIB is None:
    raise ImportError(f"exo_hri_bench's compiled core did not load: {WHY_NOT}. Reinstall with a C compiler "
                      "(gcc or clang) present: pip install -e .")


def limit(name: str) -> int:
    """A capacity of the compiled structs (``csrc/limits.h``) by name: ``max_muscles``, ``joints``,
    ``motors``, ``max_probes``, ``max_cuffs``, ``max_human``."""
    value = LIB.exo_limit(name.encode())
    if value < 0:
        raise KeyError(f"csrc/limits.h defines no capacity {name!r}")
    return value


#: A field's kind in a C table (csrc/reflect.h) -> its ctypes element type.
_KINDS = {"d": ctypes.c_double, "i": ctypes.c_int, "l": ctypes.c_long, "D": DOUBLES, "I": INTS, "A": DOUBLES,
          "p": ctypes.c_void_p}


@functools.cache
def structure(name: str) -> type[ctypes.Structure]:
    """The ctypes type of the C struct ``name`` (``plant``, ``score``, ``estimator``, ``icpg``), built
    from the field table the C side states (csrc/reflect.h): the one statement of each layout."""
    size = LIB.exo_struct_size(name.encode())
    if size < 0:
        raise KeyError(f"the compiled library states no struct {name!r}")
    rows, i = [], 0
    while True:
        off, sz, cols, kind = ctypes.c_int(), ctypes.c_int(), ctypes.c_int(), ctypes.c_char()
        field = LIB.exo_struct_field(name.encode(), i, ctypes.byref(off), ctypes.byref(sz), ctypes.byref(cols),
                                     ctypes.byref(kind))
        if field is None:
            break
        rows.append((field.decode(), off.value, sz.value, cols.value, kind.value.decode()))
        i += 1
    return build_structure(name, rows, size)


def build_structure(name: str, rows, size: int) -> type[ctypes.Structure]:
    """A ctypes Structure from C's (field, offset, size, columns, kind) rows; a RuntimeError if ctypes
    would lay it out otherwise than the compiler did (a kind or size the table states wrongly)."""
    fields = []
    for field, _, sz, cols, kind in rows:
        elem = _KINDS[kind]
        count = sz // ctypes.sizeof(elem)
        fields.append((field, elem if cols == 0 else elem * count if cols == 1 else (elem * cols) * (count // cols)))
    doc = f"csrc's struct {name!r}, built from its table."
    cls = type(f"C_{name}", (ctypes.Structure,), {"_fields_": fields, "__doc__": doc})
    bad = [f"{field}: C (offset, size) {(off, sz)}, ctypes {(getattr(cls, field).offset, getattr(cls, field).size)}"
           for field, off, sz, _, _ in rows if (getattr(cls, field).offset, getattr(cls, field).size) != (off, sz)]
    if ctypes.sizeof(cls) != size:
        bad.insert(0, f"size {size} in C, {ctypes.sizeof(cls)} in ctypes")
    if bad:
        raise RuntimeError(f"struct {name!r}: ctypes does not lay out the C table as the compiler did: "
                           f"{'; '.join(bad[:3])}; reinstall (pip install -e .)")
    return cls


def names(getter) -> tuple[str, ...]:
    """The names a C name table returns by index (``exo_score_channel``, ``exo_score_energy``), in order."""
    out, i = [], 0
    while (name := getter(i)) is not None:
        out.append(name.decode())
        i += 1
    return tuple(out)


def available() -> bool:
    """Whether the compiled library was built and loads."""
    return LIB is not None


def libmujoco() -> ctypes.CDLL:
    """The MuJoCo library the bindings loaded (the same file, so the same process-wide copy)."""
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib")))
    if not found:
        raise RuntimeError(f"libmujoco not found next to the mujoco bindings in {here}")
    return ctypes.CDLL(found[0])


_FLOAT64 = np.dtype(np.float64)


def ref(a: np.ndarray):
    """A ctypes argument for a ``DOUBLES`` parameter from a C-contiguous float64 array, made per call:
    a ``c_double`` over the array's buffer (several times cheaper than ``ndarray.ctypes``), or, for
    a read-only array, its data pointer."""
    if a.dtype != _FLOAT64 or not a.flags.c_contiguous:
        raise TypeError(f"native code needs a contiguous float64 array, got {a.dtype} "
                        f"(contiguous: {a.flags.c_contiguous})")
    return ctypes.c_double.from_buffer(a) if a.flags.writeable else a.ctypes.data_as(DOUBLES)


def pointer(a, kind=DOUBLES):
    """A ctypes pointer to a contiguous float64 (``D``) or int32 (``I``) numpy array."""
    want = np.float64 if kind is DOUBLES else np.int32
    if not (a.flags.c_contiguous and a.dtype == want):
        raise TypeError(f"native code needs a contiguous {want.__name__} array, got {a.dtype} "
                        f"(contiguous: {a.flags.c_contiguous})")
    return a.ctypes.data_as(kind)
