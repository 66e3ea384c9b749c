"""ppftool: Positive Position Feedback vibration control, from an analytic beam to a sampled loop.

The package is layered: one module per stage holds pure numerical functions (``model``,
``measure``, ``identify``, ``design``, ...), ``stagefile`` is the only code that touches HDF5,
``cli`` the only code that parses command lines, and ``plots`` the only code that draws.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ppftool")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0"
