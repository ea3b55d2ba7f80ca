"""A PostgreSQL server for the tests that need one (imported as ``servers``: pytest puts this folder on
``sys.path``)."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from typing import Any, Iterator


@contextlib.contextmanager
def postgres_server() -> Iterator[Any]:
    """pgserver's PostgreSQL on a Unix socket in a folder of its own, stopped and removed afterwards.

    Not under pytest's tmp_path: run as root, pgserver runs PostgreSQL as its own user, who cannot enter pytest's
    folders (mode 700); a folder of its own at /tmp's top level it can.
    """
    import pgserver

    folder = tempfile.mkdtemp(prefix="pgserver-")
    srv = pgserver.get_server(folder, cleanup_mode="stop")
    try:
        yield srv
    finally:
        srv.cleanup()
        shutil.rmtree(folder, ignore_errors=True)
