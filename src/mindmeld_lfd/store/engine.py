"""Opening the study database: a path or SQLAlchemy URL to an engine whose schema is at the code's head revision.

A path (``runs/study/study.db``) means a SQLite file. SQLite connections run in WAL
mode with foreign keys on and a busy timeout, so several processes can write one
file: every write transaction starts with ``BEGIN IMMEDIATE`` (it waits for the
write lock up front instead of failing when it upgrades a read lock), reads start a
plain ``BEGIN`` and see one snapshot. Any other SQLAlchemy URL (PostgreSQL for a
multi-site study) is used as given.

The schema is under Alembic migrations shipped in ``store/migrations``; opening a
store upgrades an older database to the head revision and refuses one whose
revision this code does not know (written by a newer mindmeld-lfd).
"""

from __future__ import annotations

import functools
import json
import os
import sqlite3
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.util import CommandError
from sqlalchemy import URL, Connection, Engine, create_engine, event, inspect, make_url, text
from sqlalchemy.exc import ArgumentError, DatabaseError, NoSuchModuleError, OperationalError
from sqlalchemy.pool import StaticPool

from mindmeld_lfd.errors import SchemaVersionError, StoreError, hide_url_passwords

MIGRATIONS = Path(__file__).with_name("migrations")
"""The Alembic script folder inside the installed package."""
BUSY_TIMEOUT_S = 60.0
"""How long a SQLite writer waits for another process's write lock before giving up."""
WRITE_OPTION = "mindmeld_lfd_write"
_SQLITE_HEADER = b"SQLite format 3\x00"
_PG_MIGRATION_LOCK = 0x6D6D6C66  # "mmlf": serializes concurrent first opens on PostgreSQL


def alembic_config() -> Config:
    """The Alembic configuration of the study schema (no ini file: the script folder is in the package)."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    return config


def head_revision() -> str:
    """The newest schema revision this code knows."""
    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def current_revision(engine: Engine) -> str | None:
    """The revision a database is stamped with (None for a database without the study schema)."""
    with engine.connect() as connection:
        heads = MigrationContext.configure(connection).get_current_heads()
    return heads[0] if heads else None


def database_url(target: str | Path) -> URL:
    """The SQLAlchemy URL of ``target``: a URL string as given, anything else a path to a SQLite file."""
    if isinstance(target, str) and "://" in target:
        try:
            return make_url(target)
        except (ArgumentError, ValueError) as error:  # ValueError: a port that is not a number, say
            shown = hide_url_passwords(target)
            raise StoreError(f"cannot read database URL {shown!r}: {hide_url_passwords(str(error))}") from None
    return URL.create("sqlite", database=str(Path(target).expanduser()))


def _is_memory(url: URL) -> bool:
    return url.get_backend_name() == "sqlite" and url.database in (None, "", ":memory:")


def _check_sqlite_file(url: URL, *, create: bool) -> None:
    path = Path(url.database)
    if path.is_dir():
        raise StoreError(f"{path} is a folder; give the database file inside it, e.g. {path / 'study.db'}")
    if not path.exists():
        if not create:
            where = (
                ""
                if path.is_absolute()
                else f" (relative to the current folder: {Path.cwd() / path}; in a URL an absolute path takes four "
                f"slashes, sqlite:////{path} for /{path})"
            )
            raise StoreError(
                f"no study database at {path}{where}; a study run or `mindmeld-lfd serve --db` writes one "
                "(from Python: StudyStore.create)"
            )
        path.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(path.parent, os.W_OK):
            raise StoreError(f"cannot create the study database {path}: its folder {path.parent} is not writable")
        return
    # Asked of SQLite, not by reading the file: closing any handle of the file drops every POSIX lock this process
    # holds on it, SQLite's included, and the next process to close the database would then delete the WAL of a
    # server still writing (a second store opened in the server, e.g. its export). SQLite keeps such handles open.
    probe = None
    try:
        probe = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
        probe.execute("PRAGMA schema_version").fetchone()
    except sqlite3.DatabaseError as error:
        if error.sqlite_errorcode != sqlite3.SQLITE_NOTADB:
            if not os.access(path.parent, os.W_OK):  # WAL mode: -wal and -shm are made beside the database
                raise StoreError(
                    f"cannot open the study database {path}: its folder {path.parent} is not writable, and SQLite "
                    f"needs to create {path.name}-wal and {path.name}-shm beside it; make the folder writable, or "
                    "copy the database into one that is"
                ) from None
            raise StoreError(f"cannot read the study database {path}: {error}") from None
        with open(path, "rb") as file:  # not a database, so no lock of SQLite's is held on it
            header = file.read(len(_SQLITE_HEADER))
        raise StoreError(
            f"{path} is not a SQLite database (it starts with {header[:8]!r}); give the study.db a study wrote"
            + (", or a new path to create one" if create else "")
        ) from None
    finally:
        if probe is not None:
            probe.close()


def _sqlite_connect(busy_timeout_s: float, dbapi_connection, connection_record) -> None:
    # Take BEGIN away from the sqlite3 module so that SQLAlchemy's 'begin' event decides it (see the module doc).
    dbapi_connection.isolation_level = None
    cursor = dbapi_connection.cursor()
    cursor.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
    cursor.execute("PRAGMA foreign_keys = ON")
    cursor.execute("PRAGMA journal_mode = WAL")
    cursor.execute("PRAGMA synchronous = FULL")  # each commit on disk: a power cut loses no committed trial
    cursor.close()


def _sqlite_begin(connection: Connection) -> None:
    write = connection.get_execution_options().get(WRITE_OPTION, False)
    connection.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")


def make_engine(url: URL, *, create: bool, busy_timeout_s: float = BUSY_TIMEOUT_S) -> Engine:
    """An engine for ``url`` with the store's connection settings (SQLite: WAL, foreign keys, busy timeout)."""
    backend = url.get_backend_name()
    options: dict = {"json_serializer": functools.partial(json.dumps, allow_nan=False)}
    if backend == "sqlite":
        if _is_memory(url):
            options["poolclass"] = StaticPool  # one connection, or each would see its own empty database
        else:
            _check_sqlite_file(url, create=create)
        options["connect_args"] = {"timeout": busy_timeout_s, "check_same_thread": False}
    shown = url.render_as_string(hide_password=True)
    try:
        engine = create_engine(url, **options)
    except NoSuchModuleError:
        raise StoreError(
            f"unknown database dialect {url.drivername!r} in {shown!r}; give a path to a SQLite file, "
            "sqlite:///PATH, or postgresql+psycopg://USER@HOST/DB"
        ) from None
    except ImportError as error:
        raise StoreError(f"the database driver for {shown!r} is not installed ({error})") from None
    if backend == "sqlite":
        event.listen(engine, "connect", functools.partial(_sqlite_connect, busy_timeout_s))
        event.listen(engine, "begin", _sqlite_begin)
    return engine


def check_writable(engine: Engine) -> None:
    """Refuse (:class:`StoreError`) a database this process cannot write, before anything is served from it.

    SQLite opens a file it may not write (no write permission, ``chattr +i``, a read-only disk) read-only without
    a word, and even ``BEGIN IMMEDIATE`` succeeds; only a write fails. So a write that changes nothing is tried
    (the schema's ``user_version`` set to itself) and rolled back. PostgreSQL: a read-only transaction (a hot
    standby, ``default_transaction_read_only``) is refused the same way.
    """
    shown = engine.url.render_as_string(hide_password=True)
    where = engine.url.database if engine.dialect.name == "sqlite" else shown
    try:
        with engine.execution_options(**{WRITE_OPTION: True}).connect() as connection:
            with connection.begin() as transaction:
                if engine.dialect.name == "sqlite":
                    version = int(connection.exec_driver_sql("PRAGMA user_version").scalar())
                    connection.exec_driver_sql(f"PRAGMA user_version = {version}")
                elif engine.dialect.name == "postgresql":
                    if connection.execute(text("SELECT current_setting('transaction_read_only')")).scalar() == "on":
                        raise StoreError(
                            f"the study database {shown} is read-only for this connection (a standby, or "
                            "default_transaction_read_only); give a database this user may write"
                        )
                transaction.rollback()
    except OperationalError as error:
        if getattr(error.orig, "sqlite_errorcode", None) == sqlite3.SQLITE_READONLY:
            raise StoreError(
                f"the study database {where} is read-only (no write permission for this user, an immutable file "
                "(chattr +i), or a read-only disk); make it writable, or give a copy that is"
            ) from None
        raise StoreError(f"cannot write the study database {where}: {error.orig}") from None


def migrate(engine: Engine, *, create: bool) -> str:
    """Bring the schema of ``engine``'s database to the head revision, in one write transaction; return it.

    Raises :class:`SchemaVersionError` for a revision newer than this code, and :class:`StoreError` for a
    database that holds other tables but no study schema, or (without ``create``) no schema at all.
    """
    config = alembic_config()
    script = ScriptDirectory.from_config(config)
    head = script.get_current_head()
    shown = engine.url.render_as_string(hide_password=True)
    upgrading = _older_revision(engine, script, head)  # read first: a failed write then says it was an upgrade
    try:
        with engine.execution_options(**{WRITE_OPTION: True}).connect() as connection, connection.begin():
            if engine.dialect.name == "postgresql":
                connection.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": _PG_MIGRATION_LOCK})
            current = MigrationContext.configure(connection).get_current_heads()
            if not current:
                tables = sorted(inspect(connection).get_table_names())
                if tables:
                    raise StoreError(
                        f"{shown} is a database but not a mindmeld-lfd study store (it has tables "
                        f"{', '.join(tables[:5])} and no schema revision); give another path or URL"
                    )
                if not create:
                    raise StoreError(
                        f"{shown} has no study schema yet (an empty database): `mindmeld-lfd serve --db` sets one "
                        "up (a simulated study's is DIR/study.db of `simulate ... --out DIR`; StudyStore.create(...) "
                        "in Python)"
                    )
            for revision in current:
                try:
                    script.get_revision(revision)
                except CommandError:
                    raise SchemaVersionError(
                        f"{shown} has schema revision {revision!r}, newer than this mindmeld-lfd knows (head "
                        f"{head!r}); upgrade mindmeld-lfd to read it, and do not write it with this version"
                    ) from None
            if tuple(current) != (head,):
                config.attributes["connection"] = connection
                command.upgrade(config, "head")
    except (OperationalError, DatabaseError) as error:
        if upgrading:
            raise StoreError(
                f"cannot open the study database {shown}: it has schema revision {upgrading!r} and this "
                f"mindmeld-lfd upgrades it to {head!r} on opening, which failed ({error.orig}); upgrading needs write "
                "access (for a read-only file, open a writable copy), and the older mindmeld-lfd cannot open it after"
            ) from None
        raise StoreError(f"cannot open the study database {shown}: {error.orig}") from None
    return head


def _older_revision(engine: Engine, script: ScriptDirectory, head: str) -> str | None:
    """The schema revision of ``engine``'s database when it is one this code knows, older than ``head`` (None
    otherwise: the head, none, a newer one, or unreadable), read without the write lock."""
    try:
        with engine.connect() as connection:
            current = MigrationContext.configure(connection).get_current_heads()
    except (OperationalError, DatabaseError):
        return None
    if not current or tuple(current) == (head,):
        return None
    try:
        for revision in current:
            script.get_revision(revision)
    except CommandError:  # written by a newer mindmeld-lfd: the write transaction says so
        return None
    return ", ".join(current)
