"""cffi build script (API, out-of-line) for the generated C kernels, run by ``setup.py``.

Paths are relative to the project root, where pip runs the build.
"""

from pathlib import Path

from cffi import FFI

_HEADER = Path("generated") / "kernels.h"


def _cdef() -> str:
    text = _HEADER.read_text(encoding="utf-8")
    begin, end = "/* cdef begin */", "/* cdef end */"
    return text[text.index(begin) + len(begin):text.index(end)]


ffibuilder = FFI()
ffibuilder.cdef(_cdef())
ffibuilder.set_source("acld._kernels_c", '#include "kernels.h"',
                      sources=["generated/kernels.c"], include_dirs=["generated"],
                      extra_compile_args=["-O2", "-std=c99"])
