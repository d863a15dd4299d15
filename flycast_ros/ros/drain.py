"""Taking every queued message of a subscription at once (rclpy executor mechanics).

The executor takes one message per subscription per wait; when a callback (the node's
tick) lasts longer than its timer period, the timer is ready again at once and input is
taken at the tick rate only, hidden in the queue: the node would fall behind the input
without seeing it. :func:`drain_queued` at the start of a tick keeps "newest stamp" (lag,
overload policy) true. It stops at a wall-clock deadline: under a flood (10 kHz of input,
some 0.1-0.2 ms of rclpy work per message) draining everything would take the whole tick
and the output rate would collapse; what is left stays queued (KEEP_LAST: the oldest
messages give way to the newest) for the executor and the next tick.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

from rclpy.subscription import Subscription


def drain_queued(subscriptions: Iterable[Subscription], limit: int, deadline: float) -> None:
    """Run each subscription's callback on every message already queued (at most ``limit``
    per subscription), as the executor would, one after the other, until the
    ``time.perf_counter()`` ``deadline``.

    Uses ``Subscription.handle.take_message`` as rclpy's executor does; without it (another
    rclpy) nothing is taken here and the executor's own delivery remains.
    """
    for sub in subscriptions:
        try:
            with sub.handle:
                for _ in range(limit):
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None or time.perf_counter() > deadline:
                        break
                    sub.callback(taken[0])
        except AttributeError:
            return
