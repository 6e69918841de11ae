"""ik_node's compiled fast path for its two inputs: a Twist or a JointState's raw CDR bytes to a checked array in one
C call (``gdls_ik._fast``, ``native/cdr_inputs.h``), ~3 µs less Python per input than decoding and validating them.

The fast path returns an array only for bytes the Python path (:mod:`gdls_ik.ros.cdr`, then the controller's
TwistValidator and JointStateMatcher) accepts, bitwise the array it would give; for anything else it returns None and
ik_node runs the Python path, the reference, which decodes, checks, raises and warns as it always has. Both are None
when the compiled path is off (``GDLS_IK_NATIVE=0``, or not built): then ik_node runs the Python path alone.

A JointState is matched by its names' bytes: :class:`StateLayout` learns them (where they are, their bytes, and where
each model joint is among them) from the last message the Python path decoded and matched, so the fast path knows
names only the Python path has accepted (and a model of more than ``MAX_JOINTS`` joints stays on the Python path).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from gdls_ik.compiled import MAX_JOINTS, fast
from gdls_ik.control.joint_state import JointStateMatcher
from gdls_ik.exceptions import InvalidInputError
from gdls_ik.ros.cdr import MAX_STATE_BYTES, JointStateDecoder

Array = NDArray[np.float64]
Layout = tuple[int, int, bytes, int, tuple[int, ...]]
#: ``twist_array(data, max_linear, max_angular)`` -> the base-frame twist (6,), or None; None when compiled is off.
twist_array: Callable[[bytes, float, float], Array | None] | None = fast.twist_array if fast is not None else None
#: ``joint_positions(data, StateLayout.layout)`` -> q in model order, or None; None when compiled is off.
joint_positions: Callable[[bytes, Layout], Array | None] | None = fast.joint_positions if fast is not None else None


class StateLayout:
    """The names layout ``joint_positions`` matches (``layout``: None until the Python path has accepted a state)."""

    def __init__(self) -> None:
        #: (MAX_STATE_BYTES, names' offset, names' bytes, name count, model joint → index among the names)
        self.layout: Layout | None = None
        self._learned: tuple[bytes, JointStateMatcher] | None = None

    def learn(self, decoder: JointStateDecoder, matcher: JointStateMatcher) -> None:
        """After the Python path decoded a state with ``decoder`` and ``matcher`` accepted it: its names' layout.

        O(1) when the names are the learned ones (their bytes object is the decoder's cached one)."""
        at, names_bytes, names = decoder.names_layout()
        learned = self._learned
        if learned is not None and learned[0] is names_bytes and learned[1] is matcher:
            return
        try:
            index = tuple(matcher.index_for(names).tolist())
        except InvalidInputError:  # names the matcher refuses: nothing to learn (not after an accepted state)
            self.layout, self._learned = None, None
            return
        self.layout = (MAX_STATE_BYTES, at, names_bytes, len(names), index) if len(index) <= MAX_JOINTS else None
        self._learned = (names_bytes, matcher)
