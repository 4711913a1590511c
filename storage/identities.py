"""Identities that look alike are one identity.

An email is normalised by `email-validator` (which refuses invisible and direction-changing
characters), then NFKC and case-folded, and refused when it mixes scripts into look-alikes
(`confusable-homoglyphs`, after Unicode TS #39); two emails or patient codes with the same
`skeleton` (what they look like, accents and case aside) are the same one. A name loses its
invisible characters (zero-width, soft hyphen, bidi controls) and is refused when one of its
words mixes look-alike scripts ("Dr. 李" is two scripts in two words, and fine).
"""

import unicodedata

from confusable_homoglyphs import confusables
from email_validator import EmailNotValidError, validate_email


def normal_email(text: str) -> str:
    """`text` as the one form of its address; ValueError says why it is not one."""
    try:
        address = validate_email(text.strip(), check_deliverability=False).normalized
    except EmailNotValidError as error:
        raise ValueError(str(error)) from None
    address = unicodedata.normalize("NFKC", address).casefold()
    if confusables.is_dangerous(address):
        raise ValueError("the address mixes scripts whose letters look alike")
    return address


def skeleton(text: str) -> str:
    """What `text` looks like: compatibility forms folded, marks dropped, case-folded."""
    decomposed = unicodedata.normalize("NFKD", text)
    return "".join(c for c in decomposed if not unicodedata.combining(c)).casefold()


def plain_name(text: str) -> str:
    """A person's name without invisible characters; ValueError for a mixed-script look-alike."""
    name = "".join(c for c in unicodedata.normalize("NFC", text) if unicodedata.category(c) != "Cf")
    if any(confusables.is_dangerous(word) for word in name.split()):
        raise ValueError("a word of the name mixes scripts whose letters look alike")
    return name
