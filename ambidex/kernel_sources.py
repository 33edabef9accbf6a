"""The cache key of a numba kernel that calls kernels of other files.

numba's on-disk cache (``cache=True``) keys a function on its own source file only: a kernel
that calls an edited kernel of another module would load stale machine code. numba's cache key
does include the function's closure variables, so such a kernel is built in a function whose
closure holds :func:`sources_hash` of the files it calls (read once, as a never-taken branch on
it), and an edited callee recompiles it::

    _DEPENDS = sources_hash(fused_period, dls_kernel)

    def _build():
        depends = _DEPENDS

        @njit(cache=True)
        def kernel(...):
            if len(depends) == 0:  # never: keeps the callees' hash in the cache key
                ...

The closure must hold only such plain values: a dispatcher in it would change the key in every
process (callees are module globals, resolved when the kernel compiles).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType


def sources_hash(*modules: ModuleType) -> str:
    """SHA-256 (hex) of the modules' source files, in the order given.

    Raises:
        ValueError: a module without a source file (a built-in or a namespace package).
    """
    chunks = []
    for m in modules:
        file = getattr(m, "__file__", None)
        if file is None:
            raise ValueError(f"module {m.__name__} has no source file to key a kernel on")
        chunks.append(Path(file).read_bytes())
    return hashlib.sha256(b"".join(chunks)).hexdigest()
