"""``/constants.js``: the contracts the dashboard shares with the service, as an ES module
built from `backend.contracts`, so the dashboard's JavaScript never retypes them."""

from fastapi import APIRouter, Response

from backend.contracts import javascript_module

router = APIRouter(tags=["dashboard"])

MODULE = javascript_module()


@router.get("/constants.js", include_in_schema=False)
def constants() -> Response:
    return Response(MODULE, media_type="text/javascript")
