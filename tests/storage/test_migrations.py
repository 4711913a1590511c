"""Migrations build exactly the models' schema, on SQLite and PostgreSQL, both ways."""

import argparse
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import CheckConstraint, Engine, inspect

import storage
from storage import cli
from storage.migrate import downgrade, upgrade
from storage.models import Base


def schema_differences(engine: Engine) -> list[object]:
    with engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        return compare_metadata(context, Base.metadata)


def check_constraints(engine: Engine) -> dict[str, set[str]]:
    inspector = inspect(engine)
    return {
        table: {c["name"] for c in inspector.get_check_constraints(table)}
        for table in Base.metadata.tables
    }


def test_upgrade_head_on_an_empty_database_gives_exactly_the_models_schema(engine):
    assert schema_differences(engine) == []
    # Autogenerate does not compare CHECK constraints; compare their names here.
    expected = {
        name: {c.name for c in table.constraints if isinstance(c, CheckConstraint)}
        for name, table in Base.metadata.tables.items()
    }
    assert check_constraints(engine) == expected
    assert expected["iterations"] == {
        "ck_iterations_index_positive",
        "ck_iterations_score_unless_discarded",
    }


def test_downgrade_to_base_and_upgrade_again_round_trips(engine):
    downgrade(engine, "base")
    assert inspect(engine).get_table_names() == ["alembic_version"]
    upgrade(engine)
    assert schema_differences(engine) == []


def test_db_upgrade_command_migrates_the_given_database(database_url):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["upgrade", "--database-url", database_url])
    assert args.handler(args) == 0
    engine = storage.make_engine(database_url)
    try:
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_db_upgrade_defaults_to_a_sqlite_file_in_data(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(cli.DATABASE_URL_VARIABLE, raising=False)
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["upgrade"])
    assert args.database_url == storage.DEFAULT_DATABASE_URL == "sqlite:///./data/synergyfit.db"
    assert args.handler(args) == 0
    assert (tmp_path / "data" / "synergyfit.db").is_file()


def test_upgrade_is_idempotent(engine):
    upgrade(engine)
    assert schema_differences(engine) == []
