"""Domain errors raised by the storage functions.

The backend turns them into HTTP responses at the router, so nothing here knows about HTTP.
"""


class StorageError(Exception):
    """Base class: every refusal from `storage` is one of these."""


class NotFound(StorageError):
    """The clinician, patient or session with that id does not exist."""

    def __init__(self, kind: str, key: object) -> None:
        super().__init__(f"no {kind} {key!r}")
        self.kind = kind
        self.key = key


class AlreadyExists(StorageError):
    """A unique value (patient code, clinician email) is already taken."""


class PatientHasSessions(StorageError):
    """A patient with fitting sessions cannot be deleted: their iterations are clinical records."""


class WrongState(StorageError):
    """The session's lifecycle state does not allow this (e.g. recording into a stopped session)."""

    def __init__(self, session_id: int, state: str, action: str) -> None:
        super().__init__(f"session {session_id} is {state}: cannot {action}")
        self.session_id = session_id
        self.state = state
        self.action = action


class DuplicateIteration(StorageError):
    """This (session, index) is already stored; the second write stored nothing.

    A device that lost the acknowledgement resends its reach; the caller can answer it with
    the stored row (`storage.get_iteration`) instead of counting the reach twice.
    """

    def __init__(self, session_id: int, index: int) -> None:
        super().__init__(f"session {session_id} already has iteration {index}")
        self.session_id = session_id
        self.index = index


class IterationOutOfOrder(StorageError):
    """The index is ahead of the next expected one: an earlier reach was never recorded."""

    def __init__(self, session_id: int, index: int, expected: int) -> None:
        super().__init__(f"session {session_id} expects iteration {expected}, got {index}")
        self.session_id = session_id
        self.index = index
        self.expected = expected


class AnotherSessionLive(StorageError):
    """The patient already has a running or paused session: one runs at a time."""

    def __init__(self, session_id: int | None, other_session_id: int | None) -> None:
        super().__init__(
            f"session {other_session_id} of this patient is running or paused: "
            f"stop or finish it before {'starting' if session_id else 'creating'} another"
        )
        self.session_id = session_id
        self.other_session_id = other_session_id


class AlreadyDecided(StorageError):
    """The session's result was already accepted or rejected."""


class NotAccepted(StorageError):
    """Revoking an acceptance that does not exist, or was already revoked."""

    def __init__(self, session_id: int, *, revoked: bool) -> None:
        super().__init__(
            f"session {session_id}'s acceptance was already revoked"
            if revoked
            else f"session {session_id}'s result was not accepted: there is nothing to revoke"
        )


class Superseded(StorageError):
    """Sending a session's accepted θ to the prosthesis when a later acceptance has replaced it
    as the patient's personalized synergy: the prosthesis holds the patient's θ, not an old one."""

    def __init__(self, session_id: int, by: int) -> None:
        super().__init__(
            f"session {session_id}'s accepted θ is no longer the patient's: session {by}'s"
            " acceptance replaced it (send that one, or revoke it first)"
        )
        self.by = by


class WrongProsthesis(StorageError):
    """A device acknowledged a configuration sent to another prosthesis."""

    def __init__(self, expected: str, got: str) -> None:
        super().__init__(
            f"this configuration was sent to the prosthesis {expected!r}, not {got!r}: "
            "check the patient's prosthesis serial"
        )


class NoProsthesis(StorageError):
    """Configuring a prosthesis the patient's record does not name."""

    def __init__(self, patient_id: int) -> None:
        super().__init__(
            f"patient {patient_id} has no prosthesis serial: record it on the patient first"
        )


class Archived(StorageError):
    """The patient or session is archived: restore it before changing it (or it already is)."""

    def __init__(self, kind: str, key: int, action: str | None = None) -> None:
        super().__init__(
            f"{kind} {key} is archived: restore it to {action}"
            if action
            else f"{kind} {key} is already archived"
        )


class NotArchived(StorageError):
    """Restoring what is not archived."""

    def __init__(self, kind: str, key: int) -> None:
        super().__init__(f"{kind} {key} is not archived: there is nothing to restore")


class PatientHasLiveSession(StorageError):
    """A patient with a running or paused session cannot be archived."""

    def __init__(self, patient_id: int, session_id: int) -> None:
        super().__init__(
            f"session {session_id} of patient {patient_id} is running or paused: "
            "stop it (or let it finish) before archiving the patient"
        )
        self.other_session_id = session_id


class TooManyNotes(StorageError):
    """The session already holds as many notes as a session may (`results.MAX_NOTES`)."""
