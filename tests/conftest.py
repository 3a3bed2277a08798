import json
from pathlib import Path

import pytest

from rodpump.wells import well_from_dict

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "wells"


def load_example(name: str):
    return well_from_dict(json.loads((EXAMPLES / f"{name}.json").read_text()))


@pytest.fixture(scope="session")
def well_1():
    """The seed's well 1#: belt unit, carbon-fibre over steel."""
    return load_example("seed_well_01")


@pytest.fixture(scope="session")
def rp11l_well():
    return load_example("rp11l_example")
