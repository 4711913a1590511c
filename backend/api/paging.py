"""Lists in pages: a route answers at most ``limit`` items (each list documents its default
and maximum) and, when more follow, the cursor of the next page in the ``Next-Cursor``
header; the same request with ``cursor`` set to it answers that page. A cursor is the sort
key of the last item answered, so a page never repeats or skips an item that existed when
the first was read, whatever is added meanwhile.
"""

from collections.abc import Callable, Sequence
from typing import Annotated, Any, TypeVar

from fastapi import Query, Response

from backend.schemas import MAX_ID

T = TypeVar("T")

NEXT_CURSOR = "Next-Cursor"

IdCursor = Annotated[int | None, Query(ge=1, le=MAX_ID, description="`Next-Cursor` of a page")]


def limit_query(default: int, maximum: int) -> Any:
    """The ``limit`` parameter of a list: `default` items, at most `maximum`."""
    return Query(
        ge=1, le=maximum, description=f"Items per page (default {default}, at most {maximum})"
    )


def paged(default: int, maximum: int) -> dict[int | str, dict[str, Any]]:
    """The 200 answer's documentation of a list in pages."""
    return {
        200: {
            "description": f"At most `limit` items (default {default}, at most {maximum})",
            "headers": {
                NEXT_CURSOR: {
                    "description": "The `cursor` of the next page; absent on the last",
                    "schema": {"type": "string"},
                }
            },
        }
    }


def page(
    response: Response, rows: Sequence[T], limit: int, key: Callable[[T], object]
) -> Sequence[T]:
    """The first `limit` of `rows` (read with ``limit + 1``), with the next page's cursor in
    the response's headers when there is one."""
    if len(rows) > limit:
        response.headers[NEXT_CURSOR] = str(key(rows[limit - 1]))
    return rows[:limit]
