"""The root of piston_vib's exceptions and warnings (both packages).

Every exception class of `piston_vib_core` and `piston_vib_ros` derives from `PistonVibError`, and
keeps the builtin base that says what kind of failure it is (a `ParameterError` is a `ValueError`
too), so ``except PistonVibError`` catches whatever the project raises and ``except ValueError``
keeps working. The warnings derive from `PistonVibWarning`, which one filter can silence or turn
into errors::

    warnings.simplefilter("error", PistonVibWarning)

The one exception outside the tree is `piston_vib_ros.commands.Terminated`, raised for SIGTERM: a
`BaseException` like `KeyboardInterrupt`, so that ``except Exception`` clean-up code treats it as an
abort rather than as a failure to handle.
"""

from __future__ import annotations


class PistonVibError(Exception):
    """Base of every exception piston_vib raises."""


class PistonVibWarning(PistonVibError, Warning):
    """Base of every warning piston_vib emits (a result that is returned, with a caveat)."""


__all__ = ["PistonVibError", "PistonVibWarning"]
