"""The view's tests build model shapes as ``vsbench view`` does: on the simulator's plant."""
import pytest

from host.cli.view_plant import build_plant
from host.view.shape import use_plant_builder


@pytest.fixture(autouse=True, scope="session")
def plant_builder():
    use_plant_builder(build_plant)
    yield
    use_plant_builder(None)
