"""System B's leaf parameters: one source for the skill's fields, explicit session hand-over."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from behaviours.control.hybrid_move_object import HybridMoveObjectParams, _mean
from behaviours.control.hybrid_release import HybridReleaseParams
from behaviours.control.hybrid_squeeze import HybridSqueezeParams
from behaviours.control.reach_contacts import ReachContactsParams
from executive.cli import main as ambidex
from skills.control.hybrid import HybridParams
from skills.planning.human_like import GuardedApproachParams

LEAF_MODELS = (
    ReachContactsParams,
    HybridSqueezeParams,
    HybridMoveObjectParams,
    HybridReleaseParams,
)
SKILL_MODELS = (HybridParams, GuardedApproachParams)


def _skill_fields() -> set[str]:
    names: set[str] = set()
    for model in SKILL_MODELS:
        names |= set(model.model_fields)
        for info in model.model_fields.values():
            if isinstance(info.default, BaseModel):
                names |= set(type(info.default).model_fields)
    return names


def test_no_system_b_leaf_copies_a_field_of_the_skill_models_it_nests() -> None:
    copied = {
        model.__name__: sorted(set(model.model_fields) & _skill_fields()) for model in LEAF_MODELS
    }
    # 'duration_s' of the reach and the moves is their own motion's, not the guarded approach's
    allowed = {"duration_s"}
    assert all(not set(names) - allowed for names in copied.values()), copied
    assert ReachContactsParams().hybrid == HybridParams()
    nested = ReachContactsParams.model_validate({"hybrid": {"force_n": 12.0}})
    assert nested.hybrid.force_n == 12.0 and nested.hybrid.tip_offset_m == (0.0, 0.0, 0.03)


def test_a_squeeze_takes_its_sessions_over_or_opens_them_but_not_both() -> None:
    assert HybridSqueezeParams(session_in="/ctl/reach").hybrid is None
    assert HybridSqueezeParams(hybrid=HybridParams()).session_in == ""
    for bad in ({}, {"session_in": "/ctl/reach", "hybrid": {}}):
        with pytest.raises(ValidationError, match="session_in"):
            HybridSqueezeParams.model_validate(bad)
    with pytest.raises(ValidationError, match="force_n"):
        ReachContactsParams.model_validate({"hybrid": {"force_n": -1.0}})


TREE = """\
name: unwired_grasp
scene: dual_panda
inputs: [/box/contacts]
root:
  sequence:
    name: grasp
    children:
      - reach_contacts: {name: reach, session_out: /ctl/reach}
      - hybrid_squeeze: {name: squeeze, session_in: /ctl/reach}
      - hybrid_move_object:
          name: lift
          session_in: /ctl/lifted
      - hybrid_release: {name: release}
"""


def test_validate_reports_a_session_read_that_nothing_writes_at_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = tmp_path / "unwired.yaml"
    path.write_text(TREE, encoding="utf-8")
    assert ambidex(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # the squeeze writes /ctl/grasp, which the release reads
    assert f"{path}:12:23:" in err[0] and "'/ctl/lifted'" in err[0] and "'lift'" in err[0]


def test_mean_of_a_ticks_few_values_is_numpys_mean_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    cases = [[-0.0], [-0.0, -0.0], [0.0, -0.0], [1e-3, -1e-3]]
    cases += [
        (rng.normal(size=n) * 10.0 ** rng.integers(-6, 1)).tolist() for n in range(1, 12)
    ] * 50
    for values in cases:
        got, expected = _mean(values), float(np.mean(values))
        assert (got, math.copysign(1.0, got)) == (expected, math.copysign(1.0, expected))
