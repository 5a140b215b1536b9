"""Core statements run straight on the database driver's cursor: the label routes' hot path.

SQLAlchemy's execution of an already cached statement (execution context, events, result object)
costs about 150-250 us of CPU per statement on this machine, five to eight times what the driver's
own `execute` takes; a label change runs four statements, the request gate one more. `Direct` keeps
SQLAlchemy for what it is good at - the statement is built with Core and compiled by it once per
dialect, its parameters and columns go through SQLAlchemy's own type processors (so a datetime or a
JSON value is written and read exactly as `Session.execute` would) - and runs the compiled SQL on the
DBAPI connection. The transaction stays SQLAlchemy's: the connection comes from the session (or is
an engine connection, begun here if it had not begun), which commits or rolls it back.

What is bypassed, and so handled here: the SQLite writer lock (`store.db`'s `before_cursor_execute`
hook takes it for SQLAlchemy's statements; `Direct` takes it itself before a write), and SQLAlchemy's
exception wrapping (a driver error arrives as the driver's exception, e.g. `sqlite3.IntegrityError`
or `psycopg.errors.UniqueViolation`; `integrity_errors` names both kinds for an `except`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from sqlalchemy import Connection, exc
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import Session
from sqlalchemy.sql.compiler import SQLCompiler
from sqlalchemy.sql.expression import ClauseElement

Processor = Callable[[Any], Any] | None


class _Compiled:
    """One statement compiled for one dialect: its SQL, how to order and convert its parameters,
    and how to convert the columns it returns."""

    def __init__(self, statement: ClauseElement, dialect: Dialect, write: bool) -> None:
        compiled = statement.compile(dialect=dialect)
        if not isinstance(compiled, SQLCompiler) or compiled.literal_execute_params:
            raise TypeError("Direct runs plain compiled statements only")
        self.sql = compiled.string
        self.write = write
        binds = compiled.binds
        self.names = list(compiled.positiontup or ()) if compiled.positional else list(binds)
        self.positional = compiled.positional
        self.fixed = {
            name: bind.effective_value for name, bind in binds.items() if not bind.required
        }
        self.binds: dict[str, Processor] = {
            name: bind.type.dialect_impl(dialect).bind_processor(dialect)
            for name, bind in binds.items()
        }
        self.dialect = dialect
        self.columns = list(getattr(statement, "exported_columns", ()))
        self.keys = [column.key for column in self.columns]
        self._results: list[Processor] | None = None

    def results(self, cursor: Any) -> list[Processor]:
        """The columns' result processors, made on the first execution from the executed
        `cursor`'s description: some depend on the driver's type code of the column (psycopg's
        numeric types), as SQLAlchemy's do. (Read once: psycopg builds a new description, an
        object per column, on every access.)"""
        if self._results is None:
            dialect = self.dialect
            self._results = [
                column.type.dialect_impl(dialect).result_processor(dialect, entry[1])
                for column, entry in zip(self.columns, cursor.description or (), strict=True)
            ]
        return self._results

    def parameters(self, given: dict[str, Any]) -> Sequence[Any] | dict[str, Any]:
        values = {**self.fixed, **given} if self.fixed else given
        binds = self.binds
        if self.positional:  # in the order of the placeholders (a name may occur twice)
            return [_convert(binds[name], values[name]) for name in self.names]
        return {name: _convert(binds[name], values[name]) for name in self.names}


def _fetched(compiled: _Compiled, cursor: Any) -> list[dict[str, Any]]:
    """The rows of an executed `cursor` as dicts by column key, converted as SQLAlchemy would;
    closes the cursor."""
    try:
        fetched = cursor.fetchall()
        results = compiled.results(cursor)
    finally:
        cursor.close()
    return _converted(compiled, fetched, results)


def _converted(
    compiled: _Compiled, fetched: Sequence[Sequence[Any]], results: list[Processor]
) -> list[dict[str, Any]]:
    keys = compiled.keys
    return [
        {
            key: _convert(process, value)
            for key, process, value in zip(keys, results, row, strict=True)
        }
        for row in fetched
    ]


def _convert(process: Processor, value: Any) -> Any:
    return value if process is None else process(value)  # None too: JSON None is 'null'


class Direct:
    """A Core statement (built once, at import) that runs on the DBAPI cursor; see the module
    docstring. `write`: an INSERT, UPDATE or DELETE (on SQLite it takes the writer lock first)."""

    def __init__(self, statement: ClauseElement, *, write: bool) -> None:
        self.statement = statement
        self.write = write
        self._by_dialect: dict[str, _Compiled] = {}

    def _compiled(self, dialect: Dialect) -> _Compiled:
        key = f"{dialect.name}+{dialect.driver}"
        compiled = self._by_dialect.get(key)
        if compiled is None:
            compiled = self._by_dialect[key] = _Compiled(self.statement, dialect, self.write)
        return compiled

    def rows(self, where: Session | Connection, **params: Any) -> list[dict[str, Any]]:
        """The returned rows as dicts by column key (converted as SQLAlchemy would)."""
        compiled, cursor = self._run(where, params)
        return _fetched(compiled, cursor)

    def rows_alone(self, connection: Connection, **params: Any) -> list[dict[str, Any]]:
        """`rows`, with the statement as a transaction of its own: the driver's autocommit for this
        one statement, so PostgreSQL gets no BEGIN and no COMMIT round trip (the statement is
        atomic by itself). `connection` must not be in a transaction; it is left as it was."""
        if connection.in_transaction():
            raise RuntimeError("rows_alone needs a connection outside any transaction")
        dbapi_connection: Any = connection.connection.dbapi_connection
        compiled = self._compiled(connection.dialect)
        was_autocommit = dbapi_connection.autocommit
        dbapi_connection.autocommit = True
        try:
            cursor = dbapi_connection.cursor()
            try:
                cursor.execute(compiled.sql, compiled.parameters(params))
            except BaseException:
                cursor.close()
                raise
            return _fetched(compiled, cursor)
        finally:
            dbapi_connection.autocommit = was_autocommit

    async def rows_async(
        self, connection: Any, dialect: Dialect, **params: Any
    ) -> list[dict[str, Any]]:
        """`rows` on a `psycopg.AsyncConnection` in autocommit (store/loop_db.py: PostgreSQL
        only, so no SQLite writer lock), compiled for `dialect` (the engine's, whose connections
        it mirrors)."""
        compiled = self._compiled(dialect)
        async with connection.cursor() as cursor:
            await cursor.execute(compiled.sql, compiled.parameters(params))
            fetched = await cursor.fetchall()
            return _converted(compiled, fetched, compiled.results(cursor))

    async def tuples_async(
        self, connection: Any, dialect: Dialect, **params: Any
    ) -> Sequence[Sequence[Any]]:
        """`rows_async`'s rows as the driver's tuples, in the statement's column order: converted
        only when a column has a result processor (none for text and numbers on psycopg), so a
        long list costs no per-value call."""
        compiled = self._compiled(dialect)
        async with connection.cursor() as cursor:
            await cursor.execute(compiled.sql, compiled.parameters(params))
            fetched: list[Any] = await cursor.fetchall()
            results = compiled.results(cursor)
        if all(process is None for process in results):
            return fetched
        return [tuple(map(_convert, results, row)) for row in fetched]

    def run_many(self, where: Session | Connection, rows: Sequence[dict[str, Any]]) -> int:
        """Execute a statement that returns no rows once per parameter set in `rows`, in one
        `executemany` (on PostgreSQL psycopg pipelines it: one round trip, not one per row); the
        number of rows changed in all."""
        compiled, cursor = self._run(where, None, [*rows])
        try:
            return int(cursor.rowcount)
        finally:
            cursor.close()

    def run(self, where: Session | Connection, **params: Any) -> int:
        """Execute a statement that returns no rows; the number of rows it changed."""
        _, cursor = self._run(where, params)
        try:
            return int(cursor.rowcount)
        finally:
            cursor.close()

    def _run(
        self,
        where: Session | Connection,
        params: dict[str, Any] | None,
        many: list[dict[str, Any]] | None = None,
    ) -> tuple[_Compiled, Any]:
        if isinstance(where, Session):
            connection = where.connection()  # begins the session's transaction
        else:
            connection = where
            if not connection.in_transaction():
                # SQLAlchemy begins on its first statement; this one is not its, and without a
                # transaction of its own `Connection.commit()` would commit nothing
                connection.begin()
        dbapi_connection = connection.connection.dbapi_connection
        compiled = self._compiled(connection.dialect)
        if compiled.write:
            take_writer_lock = getattr(dbapi_connection, "take_writer_lock", None)
            if take_writer_lock is not None:  # store.db's SQLite connections
                take_writer_lock()
        cursor = dbapi_connection.cursor()  # type: ignore[union-attr]
        try:
            if many is None:
                cursor.execute(compiled.sql, compiled.parameters(params or {}))
            else:
                cursor.executemany(compiled.sql, [compiled.parameters(row) for row in many])  # type: ignore[arg-type]
        except BaseException:
            cursor.close()
            raise
        return compiled, cursor


def integrity_errors(where: Session | Connection) -> tuple[type[BaseException], ...]:
    """The exceptions a constraint violation raises here: SQLAlchemy's and the driver's own."""
    connection = where.connection() if isinstance(where, Session) else where
    return (exc.IntegrityError, connection.dialect.loaded_dbapi.IntegrityError)
