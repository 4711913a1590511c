"""Clinicians: accounts and sign-in checks. Passwords are hashed with argon2id.

An account belongs to one clinic: its email is unique within the clinic (and two emails that
look alike, `identities.skeleton`, are one there), and another clinic may have an account of
its own with the same email (one person working in two clinics), which no clinic learns of.

Sign-in costs one argon2 hash whatever the email: none, one or several accounts. The accounts
of one email share a salt (the email's first account's, random when it was made), so one hash
of the password is compared with each of them; an unknown email costs one hash too. Different
salts would cost a hash per account, and the time a sign-in took would tell how many clinics
know the email. (Two accounts of one email with the same password have the same hash: a reader
of the database learns that one person chose the same password twice, nothing more.)

New hashes (and an unknown email's) are made with the parameters of one profile,
`use_password_profile`, chosen at start-up from the service's settings: RFC 9106's low-memory
argon2id profile unless a test run asks for the cheap one. A hash keeps its parameters, so an
account is checked with the parameters it was made with, and remade with today's at sign-in.

Like every function in `storage` except `record_iteration`, these add and flush but never
commit: the use case that calls them commits once.
"""

import base64
import dataclasses
import hmac
from collections.abc import Sequence

from argon2 import Parameters, PasswordHasher, extract_parameters, profiles
from argon2.exceptions import InvalidHashError
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from storage.errors import AlreadyExists, NotFound
from storage.identities import normal_email, skeleton
from storage.models import Clinician, Role

PASSWORD_PROFILES: dict[str, Parameters] = {
    "rfc9106-low-memory": profiles.RFC_9106_LOW_MEMORY,  # 64 MiB, 3 passes: ~0.2 s of CPU
    "test": dataclasses.replace(
        profiles.RFC_9106_LOW_MEMORY, time_cost=1, memory_cost=64, parallelism=1
    ),  # 64 KiB, 1 pass: well under a millisecond, and no protection of a stolen hash
}
"""The argon2id parameters a service may hash new passwords with, by name."""
DEFAULT_PASSWORD_PROFILE = "rfc9106-low-memory"

_hasher = PasswordHasher.from_parameters(PASSWORD_PROFILES[DEFAULT_PASSWORD_PROFILE])


def use_password_profile(name: str) -> None:
    """Hash new passwords, and an unknown email's at sign-in, with `PASSWORD_PROFILES[name]`
    in this process from now on (a start-up setting: `KeyError` for an unknown name)."""
    global _hasher
    _hasher = PasswordHasher.from_parameters(PASSWORD_PROFILES[name])


def _normalise(email: str) -> str:
    return email.strip().lower()


def sign_in_email(email: str) -> str:
    """An address as typed at sign-in in the form accounts keep (`identities.normal_email`:
    "Straße@Klinik.example" is "strasse@klinik.example"); text that is no address, lower-cased.
    One form for every way of typing one address, so the sign-in limit counts them as one."""
    try:
        return normal_email(email)
    except ValueError:
        return _normalise(email)


def sign_in_forms(email: str) -> set[str]:
    """The stored emails an address typed at sign-in may be: its normal form, and lower-cased
    as typed (the form of an account made by the command line, which keeps it so)."""
    return {sign_in_email(email), _normalise(email)}


def _salt(encoded: str) -> bytes | None:
    """The salt of an encoded argon2 hash (``$argon2id$v=19$m=…,t=…,p=…$salt$hash``)."""
    parts = encoded.split("$")
    if len(parts) != 6:
        return None
    try:
        return base64.b64decode(parts[4] + "=" * (-len(parts[4]) % 4), validate=True)
    except ValueError:
        return None


def _email_salt(db: Session, email: str) -> bytes | None:
    """The salt of `email`'s accounts: its first account's (None: it has none yet)."""
    first = db.scalar(
        select(Clinician.password_hash).where(Clinician.email == email).order_by(Clinician.id)
    )
    return _salt(first) if first else None


def _password_hash(db: Session, email: str, password: str) -> str:
    """`password` hashed with today's parameters and the salt of `email`'s accounts."""
    return _hasher.hash(password, salt=_email_salt(db, email))


def _hashed_like(encoded: str, password: str) -> str | None:
    """`password` hashed with the parameters and salt of `encoded`; None if it is no hash."""
    salt = _salt(encoded)
    try:
        hasher = PasswordHasher.from_parameters(extract_parameters(encoded))
    except InvalidHashError:
        return None
    return hasher.hash(password, salt=salt) if salt else None


def create_clinician(
    db: Session,
    email: str,
    password: str,
    display_name: str,
    role: Role = Role.clinician,
    *,
    clinic_id: int,
) -> Clinician:
    """A new clinician of clinic `clinic_id`; `AlreadyExists` when the clinic has an account
    with this email or one that looks like it. Other clinics' accounts play no part."""
    email = _normalise(email)
    looks = skeleton(email)
    taken = db.scalars(select(Clinician.email).where(Clinician.clinic_id == clinic_id))
    if any(skeleton(other) == looks for other in taken):
        raise AlreadyExists(f"a clinician with an email like {email!r} exists")
    clinician = Clinician(
        email=email,
        display_name=display_name,
        password_hash=_password_hash(db, email, password),
        role=role,
        clinic_id=clinic_id,
    )
    db.add(clinician)
    try:
        db.flush()
    except IntegrityError:  # made in this clinic by another request between the check and now
        db.rollback()
        raise AlreadyExists(f"a clinician with the email {email!r} exists") from None
    return clinician


def get_clinician(db: Session, clinician_id: int, *, clinic_id: int | None = None) -> Clinician:
    """The clinician; `NotFound` too when `clinic_id` is given and they work elsewhere."""
    clinician = db.get(Clinician, clinician_id)
    if clinician is None or clinic_id not in (None, clinician.clinic_id):
        raise NotFound("clinician", clinician_id)
    return clinician


def get_clinician_by_email(db: Session, email: str, *, clinic_id: int) -> Clinician | None:
    """The account of clinic `clinic_id` with this email, if it has one."""
    query = select(Clinician).where(
        Clinician.email == _normalise(email), Clinician.clinic_id == clinic_id
    )
    return db.scalars(query).first()


def list_clinicians(db: Session, *, clinic_id: int | None = None) -> Sequence[Clinician]:
    """Every clinician, or those of `clinic_id` when given."""
    query = select(Clinician).order_by(Clinician.display_name, Clinician.id)
    if clinic_id is not None:
        query = query.where(Clinician.clinic_id == clinic_id)
    return db.scalars(query).all()


def count_clinicians(db: Session) -> int:
    """For the first-admin bootstrap, which runs only while this is 0."""
    return db.scalar(select(func.count()).select_from(Clinician)) or 0


def authenticate(
    db: Session, email: str, password: str, *, clinic_id: int | None = None
) -> list[Clinician]:
    """The active accounts with this email (`sign_in_forms`; in clinic `clinic_id`, when
    given) whose password this is: none, one, or several when one person chose the same
    password in several clinics.

    One hash for every account sharing a salt and parameters (all of an email's, but for an
    account not signed in since the parameters were raised, or made by two clinics at the same
    moment); one for an unknown email. A matched account's hash is remade, by the caller's
    commit (with its sign-in audit entry), with today's parameters and the email's salt.
    """
    query = select(Clinician).where(Clinician.email.in_(sign_in_forms(email)))
    query = query.order_by(Clinician.id)
    if clinic_id is not None:
        query = query.where(Clinician.clinic_id == clinic_id)
    accounts = db.scalars(query).all()
    hashed: dict[str, str | None] = {}  # by salt and parameters: the hash up to its last "$"
    matched = []
    for account in accounts:
        setting = account.password_hash.rpartition("$")[0]
        if setting not in hashed:
            hashed[setting] = _hashed_like(account.password_hash, password)
        mine = hashed[setting]
        if mine is not None and hmac.compare_digest(mine, account.password_hash):
            matched.append(account)
    if all(mine is None for mine in hashed.values()):
        _hasher.hash(password)  # an unknown email costs a hash too
    matched = [account for account in matched if account.active]
    for account in matched:
        salt = _email_salt(db, account.email)
        stale = _hasher.check_needs_rehash(account.password_hash)
        if stale or _salt(account.password_hash) != salt:
            account.password_hash = _hasher.hash(password, salt=salt)
    return matched


def set_password(db: Session, clinician_id: int, password: str) -> None:
    clinician = get_clinician(db, clinician_id)
    clinician.password_hash = _password_hash(db, clinician.email, password)
