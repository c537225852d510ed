"""What the embedded cluster's workers run as they start (dask's worker ``preload``).

:func:`vislog.campaign.engine.connect` starts its local cluster with this module as the
workers' preload; dask imports it in each worker process and calls :func:`dask_setup`.

It keeps one line of dask's off the command's stderr: "Failed to communicate with scheduler
during heartbeat.", with its traceback. A worker logs it when a heartbeat finds the
scheduler's connection closed, which happens when the cluster closes and a heartbeat is in
flight (the embedded scheduler lives in the command's own process, so it is gone only when
the command closes it or has died). vislog reports what does go wrong on a cluster itself
(``ClusterError``, exit 5); every other message of the workers is left as it is. An external
cluster's workers (``dask worker``) are not touched.
"""

from __future__ import annotations

import logging
from typing import Any

#: The message of ``distributed.worker.Worker.heartbeat`` on a closed scheduler connection.
HEARTBEAT_AT_CLOSE = "Failed to communicate with scheduler during heartbeat."


class HeartbeatAtClose(logging.Filter):
    """Drops the records whose message is :data:`HEARTBEAT_AT_CLOSE`; passes every other."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.getMessage() != HEARTBEAT_AT_CLOSE


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, called once in each worker process of the embedded cluster."""
    logger = logging.getLogger("distributed.worker")
    if not any(isinstance(f, HeartbeatAtClose) for f in logger.filters):
        logger.addFilter(HeartbeatAtClose())
