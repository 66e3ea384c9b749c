"""Numba kernels compiled on their first call, so that importing a module that holds one is cheap.

``numba`` costs about half a second and 100 MB to import; a command that never calls a kernel
(``--help``, ``show``, ``model``) should not pay for it. :func:`lazy_njit` is ``numba.njit``
with ``cache=True`` whose import and compilation wait for the first call.

Numba keeps its cache in ``__pycache__`` beside the source file and, when that folder is not
writable (an installed, read-only package), in the user's cache folder (``NUMBA_CACHE_DIR``, or
``~/.cache/numba``): a read-only install still compiles once per user, not once per process.
"""

import functools


class LazyKernel:
    """A function that :func:`lazy_njit` compiles with ``numba.njit`` when first called.

    Attributes
    ----------
    py_func : callable
        The plain-Python function (as numba's dispatchers call it).
    """

    def __init__(self, function, options: dict):
        functools.update_wrapper(self, function)
        self.py_func = function
        self._options = options
        self._dispatcher = None

    @property
    def dispatcher(self):
        """The numba dispatcher (imports numba and loads or compiles the kernel)."""
        if self._dispatcher is None:
            from numba import njit

            self._dispatcher = njit(**self._options)(self.py_func)
        return self._dispatcher

    def __call__(self, *args):
        return self.dispatcher(*args)


def lazy_njit(function=None, **options):
    """``numba.njit(cache=True, **options)``, imported and compiled on the first call.

    Use it bare (``@lazy_njit``) or with numba's options (``@lazy_njit(fastmath=False)``). A
    kernel that calls another must call its ``dispatcher``.

    Examples
    --------
    >>> @lazy_njit(cache=False)  # a doctest has no source file to cache beside
    ... def twice(x):
    ...     return 2 * x
    >>> twice(21.0)
    42.0
    """
    options = {"cache": True, **options}
    if function is None:
        return lambda f: LazyKernel(f, options)
    return LazyKernel(function, options)
