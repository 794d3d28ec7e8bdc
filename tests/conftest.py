import os

import numpy as np
import pytest
from hypothesis import settings as _hyp_settings

# CI (.ci/run sets FBWHQ_CI=1) runs the property tests on hypothesis's derandomized examples, so a landing
# is not decided by the draw of the day; run locally (no FBWHQ_CI) they explore new random examples.
_hyp_settings.register_profile("fbwhq-ci", derandomize=True, print_blob=True)
if os.environ.get("FBWHQ_CI") == "1":
    _hyp_settings.load_profile("fbwhq-ci")

from fbwhq.consistency import half_unit


def printed_tol(value, digits):
    """Half a unit in the last printed digit of a number printed with ``digits`` significant digits."""
    return float(half_unit(value, digits))


def assert_printed(found, printed, digits, what=""):
    """``found`` rounds to ``printed`` at its printed precision."""
    tol = printed_tol(printed, digits)
    assert abs(found - printed) <= tol * (1 + 1e-9), f"{what}: {found!r} vs printed {printed!r} (+/- {tol:g})"


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(autouse=True, scope="session")
def _design_cache(tmp_path_factory):
    """Reports with designs cache them (fbwhq.report.campaign): in a temporary folder, not ~/.cache."""
    import os

    os.environ.setdefault("FBWHQ_CACHE_DIR", str(tmp_path_factory.mktemp("design-cache")))


#: The 18 seed cases (Campos & Marques 2021's flight conditions), as the campaign designs them.
SEED_CASES = ("1a", "1b", "1c", "1d", "1e", "1f", "1g", "1h", "1i", "1j",
              "2a", "2b", "2c", "2d", "2e", "2f", "2g", "2h")


@pytest.fixture(scope="session")
def campaign_designs():
    """``{case: design JSON dict}`` of the 18 seed cases as ``fbwhq report --all --design`` makes them (robust,
    c.g. partner), on a pool of 2 forked from the test process (safe since Clarabel runs on one thread:
    tests/test_solver_threads.py); once per session, for the modules that draw the campaign's figures."""
    from fbwhq.model import load_model
    from fbwhq.report import campaign

    out = campaign.design_all([load_model(c) for c in SEED_CASES], robust=True, progress=False, workers=2)
    bad = [(c, r) for c, r in zip(SEED_CASES, out) if not isinstance(r, dict)]
    assert not bad, bad
    return dict(zip(SEED_CASES, out))
