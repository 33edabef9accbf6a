"""ambidex: shared vocabulary that every layer may import (errors, events, servo records).

The layers themselves are the top-level packages ``executive``, ``behaviours``, ``skills`` and
``drivers`` (see README); this package holds only what all of them must agree on.
"""

__version__ = "0.1.0"
