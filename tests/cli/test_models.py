"""``pfields models``: every registered model, from pfields.cameras.describe."""

from __future__ import annotations

import json

import pytest

import pfields as pf
import pfields.interop  # registers the COLMAP, OpenCV and GeoCalib names
from pfields.cameras import MODELS, describe, describe_all
from pfields.cli import main


def test_the_table_has_every_model_and_its_names(capsys):
    assert main(["models"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line for line in lines[1 : 1 + len(MODELS)]}
    assert list(rows) == list(MODELS)
    for d in describe_all():
        for names in d.names.values():
            for name in names:
                assert name in rows[d.model]
        for p in MODELS[d.model].parameters:
            assert (p.name + "*" if p.estimated else p.name) in rows[d.model].split()


def test_json_is_describe_of_every_model(capsys):
    assert main(["models", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data == [d.as_dict() for d in describe_all()]


def test_one_model_in_detail(capsys):
    assert main(["models", pf.BrownConrady.model]) == 0
    out = capsys.readouterr().out
    d = describe(pf.BrownConrady.model)
    for p in d.parameters:
        line = next(line for line in out.splitlines() if line.split()[:1] == [p.name])
        assert p.domain in line
        assert ("fitted by default" in line) == p.estimated
    assert "OPENCV" in out
    assert main(["models", pf.KannalaBrandt.model, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == describe(pf.KannalaBrandt.model).as_dict()


def test_an_unknown_model_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["models", "no_such_model"])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
