import pytest
from support import cleanup


@pytest.fixture(scope="session", autouse=True)
def _remove_extracted_fmus():
    yield
    cleanup()
