from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Request, Response

from ..deps import ReadAccess, RedisDep, ScadaAccess, SettingsDep, WellId
from ..schemas import CardBatch, CardIn, Diagnosis
from ..services import card_detail, card_history, card_plot, diagnose_batch, diagnose_card

router = APIRouter(tags=["cards"])
CardId = Annotated[str, Path(max_length=100, pattern=r"^[A-Za-z0-9._:-]+$")]


# The intake is CPU-bound and its Redis calls take tens of microseconds: it runs on the event loop
# (async def) rather than paying a thread hand-off per card.
@router.post("/v1/wells/{well_id}/cards", response_model=Diagnosis)
async def post_card(well_id: WellId, card: CardIn, request: Request, redis: RedisDep, settings: SettingsDep,
              _: ScadaAccess) -> dict:
    """Diagnose one measured card with the well's model (the fleet model until it has one) and
    store it in the well's history. Re-posting a ``card_id`` returns the stored result."""
    return diagnose_card(redis, request.app.state.registry, settings, well_id, card)


@router.post("/v1/cards:batch")
def post_batch(batch: CardBatch, request: Request, redis: RedisDep, settings: SettingsDep, _: ScadaAccess) -> dict:
    """Many cards of many wells in one call; per-item results or errors, in order."""
    return diagnose_batch(redis, request.app.state.registry, settings, batch.cards)


@router.post("/v1/diagnose", response_model=Diagnosis)
def post_diagnose(card: CardIn, request: Request, redis: RedisDep, settings: SettingsDep, _: ScadaAccess) -> dict:
    """A card of no registered well: the fleet model's answer (shape only). Not stored."""
    return diagnose_card(redis, request.app.state.registry, settings, None, card)


@router.get("/v1/wells/{well_id}/cards")
def get_cards(well_id: WellId, redis: RedisDep, _: ReadAccess,
              offset: Annotated[int, Query(ge=0)] = 0, limit: Annotated[int, Query(ge=1, le=500)] = 50) -> dict:
    """The well's diagnosis history, newest first."""
    return card_history(redis, well_id, offset, limit)


@router.get("/v1/wells/{well_id}/cards/{card_id}")
def get_card(well_id: WellId, card_id: CardId, redis: RedisDep, _: ReadAccess) -> dict:
    return card_detail(redis, well_id, card_id)


@router.get("/v1/wells/{well_id}/cards/{card_id}/plot.png", response_class=Response)
def get_card_plot(well_id: WellId, card_id: CardId, redis: RedisDep, _: ReadAccess) -> Response:
    """The card with the static load lines F_smax, F_smin and its diagnosis."""
    return Response(card_plot(redis, well_id, card_id), media_type="image/png")
