"""A retry that asks why: a decorator that runs its child again only for the failures that
may pass by trying again from where the robot is now.
"""

from __future__ import annotations

import logging
from collections.abc import Collection

from py_trees.behaviour import Behaviour
from py_trees.common import Access, Status
from py_trees.decorators import Decorator

from bt_envtool.behaviours import keys
from bt_envtool.errors import ErrorCode

_log = logging.getLogger(__name__)


class RetryWhileHolding(Decorator):
    """Run the child again (at most ``num_failures - 1`` times) when it fails with one of
    ``codes`` while the hands still hold the object; any other failure, or the last one,
    passes up as it is (its error stays on /task/error).

    The carry's use: a carry stopped before floor it could not see, or by a base that got
    no further (the follower's stall watchdog), is planned again from where it stands, on
    the map as it is now, instead of ending the attempt, whose recovery puts the object down
    on the floor where the PR2 cannot pick it up again (the regrasp corridor with the narrow
    arm posture ended so).

    Inputs: /task/error (TaskError | None), /manipulation/held.
    """

    def __init__(self, name: str, child: Behaviour, num_failures: int, codes: Collection[ErrorCode]) -> None:
        super().__init__(name=name, child=child)
        self.num_failures = num_failures
        self.codes = frozenset(codes)
        self.failures = 0
        self._bb = self.attach_blackboard_client(name=name)
        for key in (keys.ERROR, keys.HELD, keys.TICK):
            self._bb.register_key(key=key, access=Access.READ)

    def initialise(self) -> None:
        self.failures = 0

    def update(self) -> Status:
        status = self.decorated.status
        if status != Status.FAILURE:
            self.feedback_message = f"{status.value} [{self.failures} retried]"
            return status
        self.failures += 1
        error = self._get(keys.ERROR)
        tick = self._get(keys.TICK)
        retryable = isinstance(error, keys.TaskError) and error.tick == tick and error.code in self.codes
        if retryable and self._get(keys.HELD) is not None and self.failures < self.num_failures:
            assert isinstance(error, keys.TaskError)
            self.feedback_message = (
                f"{error.code} in {error.source}: again from here ({self.failures}/{self.num_failures})"
            )
            _log.info("%s: %s", self.name, self.feedback_message)
            return Status.RUNNING
        self.feedback_message = f"failed [{self.failures}/{self.num_failures}]"
        return Status.FAILURE

    def _get(self, key: str) -> object:
        return self._bb.get(key) if self._bb.exists(key) else None
