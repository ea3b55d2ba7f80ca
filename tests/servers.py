"""A PostgreSQL server for the tests that need one (imported as ``servers``: pytest puts this folder on
``sys.path``)."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

#: Durability a test server does not need: its data folder is deleted when the test ends, and no test crashes the
#: server itself (the tests SIGKILL workers, whose transactions the server rolls back either way). Transactions,
#: row locks and isolation, what the studies rely on, are unchanged. These made a server's start 4 s -> 0.7 s and
#: its stop 3-14 s (a shutdown checkpoint, under load) -> 0.1 s.
_TEST_SETTINGS = "fsync = off\nsynchronous_commit = off\nfull_page_writes = off\n"


@contextlib.contextmanager
def _initdb_without_sync() -> Iterator[None]:
    """pgserver's initdb with ``--no-sync`` and ``_TEST_SETTINGS`` appended to the new cluster's
    postgresql.conf (pgserver 0.1 runs initdb with fixed arguments; where its layout differs, it runs as is)."""
    import pgserver.postgres_server as module

    original = getattr(module, "initdb", None)
    if original is None:
        yield
        return

    def initdb(args, *, pgdata, **kwargs):
        out = original([*args, "--no-sync"], pgdata=pgdata, **kwargs)
        with open(Path(pgdata) / "postgresql.conf", "a", encoding="utf-8") as conf:
            conf.write(_TEST_SETTINGS)
        return out

    module.initdb = initdb
    try:
        yield
    finally:
        module.initdb = original


@contextlib.contextmanager
def postgres_server() -> Iterator[Any]:
    """pgserver's PostgreSQL on a Unix socket in a folder of its own, stopped and removed afterwards.

    Not under pytest's tmp_path: run as root, pgserver runs PostgreSQL as its own user, who cannot enter pytest's
    folders (mode 700); a folder of its own at /tmp's top level it can.
    """
    import pgserver
    from pgserver._commands import pg_ctl

    folder = tempfile.mkdtemp(prefix="pgserver-")
    with _initdb_without_sync():
        srv = pgserver.get_server(folder, cleanup_mode="stop")
    try:
        yield srv
    finally:
        # Stopped at once ("immediate": no shutdown checkpoint, the folder is removed next); then pgserver only
        # forgets the handle.
        with contextlib.suppress(Exception):
            pg_ctl(["-w", "-m", "immediate", "stop"], pgdata=srv.pgdata, user=srv.system_user)
            srv.cleanup_mode = None
        srv.cleanup()
        shutil.rmtree(folder, ignore_errors=True)
