"""`synergyfit clinic add NAME --admin-email EMAIL`: a new clinic and its first admin.

Clinics share one service and one database but see nothing of each other; from then on the
clinic's admin adds its clinicians in the dashboard. The admin's password comes from
``$SYNERGYFIT_ADMIN_PASSWORD``, which keeps it out of the process list and shell history.
"""

import argparse
import os
import sys

import storage
from backend.contracts import AuditAction
from backend.settings import Settings
from storage import identities


def add_arguments(parser: argparse.ArgumentParser) -> None:
    commands = parser.add_subparsers(dest="clinic_command", required=True)
    add = commands.add_parser("add", help="a new clinic and its first admin")
    add.add_argument("name", help="the clinic's name, as reports print it")
    add.add_argument("--admin-email", required=True)
    add.add_argument("--admin-name", default="Administrator")
    add.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    add.set_defaults(handler=add_clinic)


def add_clinic(args: argparse.Namespace) -> int:
    password = os.environ.get("SYNERGYFIT_ADMIN_PASSWORD", "")
    if len(password) < 10:
        print("synergyfit clinic: set $SYNERGYFIT_ADMIN_PASSWORD (10+ characters)", file=sys.stderr)
        return 2
    try:
        email = identities.normal_email(args.admin_email)
    except ValueError as error:  # the dashboard's form refuses the same addresses
        print(f"synergyfit clinic: --admin-email: {error}", file=sys.stderr)
        return 2
    settings = Settings(**({"database_url": args.database_url} if args.database_url else {}))
    storage.use_password_profile(settings.password_hash_profile)
    engine = storage.make_engine(settings.database_url)
    try:
        storage.upgrade(engine)
        with storage.make_sessionmaker(engine)() as db:
            clinic = storage.create_clinic(db, args.name)
            admin = storage.create_clinician(
                db,
                email,
                password,
                args.admin_name,
                storage.Role.admin,
                clinic_id=clinic.id,
            )
            storage.audit(
                db,
                AuditAction.create_clinic,
                None,
                detail={"clinic_id": clinic.id, "admin_id": admin.id},
            )
            db.commit()
    except storage.AlreadyExists as error:
        print(f"synergyfit clinic: {error}", file=sys.stderr)
        return 1
    finally:
        engine.dispose()
    print(f"clinic {clinic.id} {clinic.name!r}, admin {admin.email}")
    return 0
