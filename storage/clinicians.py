"""Clinicians: accounts and sign-in checks. Passwords are hashed with argon2id.

Like every function in `storage` except `record_iteration`, these add and flush but never
commit: the use case that calls them commits once.
"""

from collections.abc import Sequence
from functools import cache

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from storage.errors import AlreadyExists, NotFound
from storage.identities import skeleton
from storage.models import Clinician, Role

_hasher = PasswordHasher()  # argon2-cffi's defaults: RFC 9106's low-memory argon2id profile


@cache
def _dummy_hash() -> str:
    """Verified against when the email is unknown, so a wrong email costs as long as a wrong
    password and sign-in timing does not reveal who has an account. Made on first use: a
    hash takes a good fraction of a second, which `import storage` should not pay."""
    return _hasher.hash("not a password")


def _normalise(email: str) -> str:
    return email.strip().lower()


def create_clinician(
    db: Session,
    email: str,
    password: str,
    display_name: str,
    role: Role = Role.clinician,
    *,
    clinic_id: int,
) -> Clinician:
    """A new clinician of clinic `clinic_id`. Emails are unique across clinics: one sign-in
    form serves them all; and two that look alike (`identities.skeleton`) are one."""
    email = _normalise(email)
    looks = skeleton(email)
    if any(skeleton(taken) == looks for taken in db.scalars(select(Clinician.email))):
        raise AlreadyExists(f"a clinician with an email like {email!r} exists")
    clinician = Clinician(
        email=email,
        display_name=display_name,
        password_hash=_hasher.hash(password),
        role=role,
        clinic_id=clinic_id,
    )
    db.add(clinician)
    db.flush()
    return clinician


def get_clinician(db: Session, clinician_id: int, *, clinic_id: int | None = None) -> Clinician:
    """The clinician; `NotFound` too when `clinic_id` is given and they work elsewhere."""
    clinician = db.get(Clinician, clinician_id)
    if clinician is None or clinic_id not in (None, clinician.clinic_id):
        raise NotFound("clinician", clinician_id)
    return clinician


def get_clinician_by_email(db: Session, email: str) -> Clinician | None:
    return db.scalars(select(Clinician).where(Clinician.email == _normalise(email))).first()


def list_clinicians(db: Session, *, clinic_id: int | None = None) -> Sequence[Clinician]:
    """Every clinician, or those of `clinic_id` when given."""
    query = select(Clinician).order_by(Clinician.display_name, Clinician.id)
    if clinic_id is not None:
        query = query.where(Clinician.clinic_id == clinic_id)
    return db.scalars(query).all()


def count_clinicians(db: Session) -> int:
    """For the first-admin bootstrap, which runs only while this is 0."""
    return db.scalar(select(func.count()).select_from(Clinician)) or 0


def authenticate(db: Session, email: str, password: str) -> Clinician | None:
    """The active clinician with this email and password, else None.

    Re-hashes the password when argon2's parameters have been raised since it was set; the
    caller's commit (with its sign-in audit entry) stores the new hash.
    """
    clinician = get_clinician_by_email(db, email)
    try:
        _hasher.verify(clinician.password_hash if clinician else _dummy_hash(), password)
    except (VerifyMismatchError, InvalidHashError):
        return None
    if clinician is None or not clinician.active:
        return None
    if _hasher.check_needs_rehash(clinician.password_hash):
        clinician.password_hash = _hasher.hash(password)
    return clinician


def set_password(db: Session, clinician_id: int, password: str) -> None:
    get_clinician(db, clinician_id).password_hash = _hasher.hash(password)
