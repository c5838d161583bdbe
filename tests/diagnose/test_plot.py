"""`--plot` (flexarm.diagnose.plot): a panel per finding, drawn from the diagnosis alone."""
from dataclasses import replace

import pytest

from flexarm.derive.armfile import load_arm
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.plot import plot
from flexarm.diagnose.recording import load_recording
from flexarm.diagnose.result import NamedFinding
from tests.support import ARM, REC


@pytest.fixture(scope="module")
def spec_diagnosis():
    arm = load_arm(ARM)
    return diagnose(arm, load_recording(REC, arm))


def test_a_named_effect_chosen_with_the_terms_gets_its_panel(spec_diagnosis, tmp_path):
    """A named effect the search beyond the vocabulary added beside its terms has no step, so
    no per-pose evidence (None): the plot draws its panel without one instead of failing."""
    res = spec_diagnosis
    f = res.findings[0]
    assert isinstance(f, NamedFinding) and res.evidence[0] is not None
    added = replace(f, entered=None, evidence="chosen with the terms", delta_bic=0.0, delta_ebic=0.0)
    both = replace(res, findings=res.findings + (added,), evidence=res.evidence + (None,))
    plot(both, tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
