"""``pfields evaluate``: the same numbers as the API; bad files reported by name, not fatal."""

import csv
import io
import json
import math

import numpy as np
import pytest

import pfields as pf
import pfields.cli.evaluate
from pfields.cli import main

CAMERAS = {
    "a.npz": (
        pf.Pinhole.from_degrees(24, 16, vfov_deg=60, roll_deg=5, pitch_deg=10),
        pf.Pinhole.from_degrees(24, 16, vfov_deg=55, roll_deg=2, pitch_deg=14),
    ),
    "b.npz": (
        pf.Pinhole.from_degrees(20, 20, vfov_deg=70, pitch_deg=-20),
        pf.Pinhole.from_degrees(20, 20, vfov_deg=72, roll_deg=-6, pitch_deg=-28),
    ),
    "c.npz": (
        pf.UnifiedSpherical.from_fov(18, 12, math.radians(100), xi=0.8, pitch=0.3),
        pf.UnifiedSpherical.from_fov(18, 12, math.radians(90), xi=0.8, roll=0.1, pitch=0.25),
    ),
}


@pytest.fixture
def folders(tmp_path):
    """GT and PRED folders with the three pairs above."""
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    for name, (g, p) in CAMERAS.items():
        pf.save_field(gt / name, pf.perspective_field(g), camera=g)
        pf.save_field(pred / name, pf.perspective_field(p))
    return pred, gt


def api_errors(pred, gt, names, **kwargs):
    return {
        n: pf.field_errors(pf.load_field(pred / n), pf.load_field(gt / n), **kwargs) for n in names
    }


def run(capsys, *argv):
    status = main(["evaluate", *map(str, argv)])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("protocol", ["paper", "pooled", "evaluator"])
def test_json_equals_the_api(folders, capsys, protocol):
    pred, gt = folders
    status, out, err = run(capsys, pred, gt, "--json", "--protocol", protocol)
    assert (status, err) == (0, "")
    report = json.loads(out)
    errors = api_errors(pred, gt, sorted(CAMERAS))
    # JSON floats round-trip exactly: the numbers are identical, not just close.
    assert report["summary"] == pf.aggregate(list(errors.values()), protocol).as_dict()
    assert report["images"] == {n: e.as_dict() for n, e in errors.items()}
    assert report["failed"] == {}


def test_table_shows_the_paper_numbers(folders, capsys):
    pred, gt = folders
    status, out, _ = run(capsys, pred, gt)
    assert status == 0
    s = pf.aggregate(list(api_errors(pred, gt, sorted(CAMERAS)).values()))
    lines = out.splitlines()
    assert "3 image(s)" in lines[0]
    assert "protocol paper" in lines[0]
    assert "< 5° (%)" in lines[1]
    up = lines[2].split()
    assert up[0] == "Up"
    assert [float(v) for v in up[1:]] == [
        round(s.up_mean_deg, 3),
        round(s.up_median_deg, 3),
        round(100 * s.up_within, 2),
    ]
    lat = lines[3].split()
    assert lat[0] == "Latitude"
    assert float(lat[1]) == round(s.latitude_mean_deg, 3)


def test_csv_rows_equal_the_api(folders, capsys):
    pred, gt = folders
    status, out, _ = run(capsys, pred, gt, "--csv", "--threshold-deg", "3")
    assert status == 0
    rows = list(csv.DictReader(io.StringIO(out)))
    errors = api_errors(pred, gt, sorted(CAMERAS), threshold_deg=3)
    assert [r["name"] for r in rows] == [*sorted(CAMERAS), "<paper>"]
    for row in rows[:-1]:
        e = errors[row["name"]]
        assert float(row["up_mean_deg"]) == e.up_mean_deg
        assert float(row["latitude_within"]) == e.latitude_within
        assert int(row["pixel_count"]) == e.pixel_count
    s = pf.aggregate(list(errors.values()))
    assert float(rows[-1]["up_median_deg"]) == s.up_median_deg
    assert s.threshold_deg == 3.0


def test_two_files(folders, capsys):
    pred, gt = folders
    status, out, _ = run(capsys, pred / "b.npz", gt / "b.npz", "--json")
    assert status == 0
    e = api_errors(pred, gt, ["b.npz"])["b.npz"]
    assert json.loads(out)["images"] == {"b.npz": e.as_dict()}


def test_bad_files_are_reported_by_name_and_skipped(folders, capsys):
    pred, gt = folders
    (pred / "garbage.npz").write_bytes(b"not a zip file")
    (gt / "garbage.npz").write_bytes(b"not a zip file")
    small = pf.perspective_field(pf.Pinhole.from_degrees(8, 8, vfov_deg=60))
    pf.save_field(pred / "shape.npz", small)
    pf.save_field(gt / "shape.npz", small[:4])
    pf.save_field(pred / "lonely.npz", small)
    pf.save_field(gt / "orphan.npz", small)
    np.savez(pred / "keys.npz", up=small.up)
    np.savez(gt / "keys.npz", up=small.up)
    status, out, err = run(capsys, pred, gt, "--json")
    assert status == 1
    report = json.loads(out)
    assert sorted(report["images"]) == sorted(CAMERAS)  # the good ones were evaluated
    failed = report["failed"]
    assert sorted(failed) == ["garbage.npz", "keys.npz", "lonely.npz", "orphan.npz", "shape.npz"]
    assert "not a readable .npz" in failed["garbage.npz"]
    assert "missing keys" in failed["keys.npz"]
    assert "no ground truth" in failed["lonely.npz"]
    assert "no prediction" in failed["orphan.npz"]
    assert "same shape" in failed["shape.npz"]
    for name in failed:
        assert f"pfields evaluate: {name}: " in err
    errors = api_errors(pred, gt, sorted(CAMERAS))
    assert report["summary"] == pf.aggregate(list(errors.values())).as_dict()


def test_masks(folders, capsys, tmp_path):
    pred, gt = folders
    masks = tmp_path / "masks"
    masks.mkdir()
    rng = np.random.default_rng(1)
    expected = {}
    for name, (g, _) in CAMERAS.items():
        mask = rng.random((g.height, g.width)) < 0.5
        if name == "b.npz":
            pf.write_image(masks / "b.png", (255 * mask).astype(np.uint8))
        else:
            np.save(masks / name.replace(".npz", ".npy"), mask.astype(np.uint8))
        expected[name] = pf.field_errors(
            pf.load_field(pred / name), pf.load_field(gt / name), mask=mask
        ).as_dict()
    status, out, _ = run(capsys, pred, gt, "--json", "--mask-dir", masks)
    assert status == 0
    assert json.loads(out)["images"] == expected
    (masks / "c.npy").unlink()
    status, out, err = run(capsys, pred, gt, "--json", "--mask-dir", masks)
    assert status == 1
    assert "c.npz: no mask c.npy or c.png" in err
    assert sorted(json.loads(out)["images"]) == ["a.npz", "b.npz"]


def test_usage_errors(folders, capsys, tmp_path):
    pred, gt = folders
    status, _, err = run(capsys, pred, gt / "a.npz")
    assert status == 2
    assert "both be folders or both be files" in err
    status, _, err = run(capsys, pred, gt, "--threshold-deg", "0")
    assert status == 2
    assert "--threshold-deg" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    status, _, err = run(capsys, empty, empty)
    assert status == 1
    assert "no image could be evaluated" in err
    with pytest.raises(SystemExit):
        main(["evaluate", str(pred), str(gt), "--json", "--csv"])


def test_wrong_mask_is_reported(folders, capsys, tmp_path):
    pred, gt = folders
    masks = tmp_path / "masks"
    masks.mkdir()
    for name, (g, _) in CAMERAS.items():
        np.save(masks / name.replace(".npz", ".npy"), np.ones((g.height, g.width), bool))
    np.save(masks / "a.npy", np.ones((3, 3), bool))
    np.save(masks / "b.npy", np.zeros((20, 20), bool))
    status, out, err = run(capsys, pred, gt, "--json", "--mask-dir", masks)
    assert status == 1
    assert "a.npz: mask must have shape (16, 24); got (3, 3)" in err
    assert "b.npz: no pixel is valid in both fields and inside mask" in err
    assert list(json.loads(out)["images"]) == ["c.npz"]


# -- at scale: workers, streamed rows, malformed files -------------------------------------


@pytest.fixture
def many(tmp_path):
    """24 pairs (enough for two processes) and one malformed prediction."""
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    rng = np.random.default_rng(0)
    for k in range(24):
        g = pf.Pinhole.from_degrees(20, 16, vfov_deg=60, roll_deg=rng.uniform(-9, 9))
        p = pf.Pinhole.from_degrees(20, 16, vfov_deg=62, pitch_deg=rng.uniform(-9, 9))
        pf.save_field(gt / f"v{k:02d}.npz", pf.perspective_field(g, dtype=np.float32))
        pf.save_field(pred / f"v{k:02d}.npz", pf.perspective_field(p, dtype=np.float32))
    (pred / "v05.npz").write_bytes(b"PK\x03\x04 truncated zip")
    return pred, gt


def test_workers_give_the_same_result(many):
    from pfields.evaluation import evaluate_paths
    from pfields.runner import process_pool

    pred, gt = many
    one = evaluate_paths(pred, gt, protocol="pooled")
    with process_pool(2, preload=("pfields.evaluation",)) as pool:
        two = evaluate_paths(pred, gt, protocol="pooled", executor=pool)
    assert one.as_dict() == two.as_dict()
    assert list(two.errors) == sorted(two.errors)
    assert "v05.npz" in two.failures
    assert len(two.errors) == 23
    # the per-pixel arrays are kept for the pooled protocol only
    assert two.errors["v00.npz"].up_errors.size == 320
    paper = evaluate_paths(pred, gt, workers=2)
    assert paper.errors["v00.npz"].up_errors.size == 0
    assert paper.summary == pf.aggregate(list(one.errors.values()))


def test_rows_stream_as_jsonl_and_csv(many, capsys):
    pred, gt = many
    status, out, err = run(capsys, pred, gt, "--jsonl", "--workers", "2")
    assert status == 1
    lines = [json.loads(line) for line in out.splitlines()]
    assert [r["name"] for r in lines[:-1]] == [f"v{k:02d}.npz" for k in range(24)]
    assert "failed" in lines[5]
    assert "not a readable .npz" in lines[5]["failed"]
    errors = api_errors(pred, gt, [f"v{k:02d}.npz" for k in range(24) if k != 5])
    assert lines[0] == {"name": "v00.npz", **errors["v00.npz"].as_dict()}
    assert lines[-1] == {"summary": pf.aggregate(list(errors.values())).as_dict()}
    assert err.count("\n") == 1  # the failure, named
    status, out, _ = run(capsys, pred, gt, "--csv")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [r["name"] for r in rows][-2:] == ["v23.npz", "<paper>"]
    assert len(rows) == 24


def test_progress_on_request(many, capsys):
    pred, gt = many
    status, _, err = run(capsys, pred, gt, "--progress", "--json")
    assert status == 1
    assert "24/24 pairs" in err


@pytest.mark.parametrize("kind", ["empty", "folder", "pickle", "huge_shape", "bad_meta"])
def test_any_malformed_file_is_skipped_by_name(folders, capsys, kind):
    pred, gt = folders
    target = pred / "m.npz"
    pf.save_field(gt / "m.npz", pf.perspective_field(pf.Pinhole.from_degrees(8, 8, vfov_deg=60)))
    if kind == "empty":
        target.write_bytes(b"")
    elif kind == "folder":
        target.mkdir()
    elif kind == "pickle":
        np.savez(target, up=np.array([object()]), latitude=np.zeros(1), valid=np.ones(1, bool),
                 metadata=np.array("{}"))  # fmt: skip
    elif kind == "huge_shape":
        meta = np.array(json.dumps({"conventions": pf.conventions.CONVENTIONS_ID}))
        np.savez(target, up=np.zeros((8, 9, 2)), latitude=np.zeros((8, 9)),
                 valid=np.ones((8, 9), bool), metadata=meta)  # fmt: skip
    else:
        np.savez(target, up=np.zeros((1, 2)), latitude=np.zeros(1), valid=np.ones(1, bool),
                 metadata=np.array("[not json"))  # fmt: skip
    status, out, err = run(capsys, pred, gt, "--json")
    report = json.loads(out)
    assert sorted(report["images"]) == sorted(CAMERAS)  # the others were evaluated
    if kind == "folder":  # not a file: no prediction for the name
        assert "m.npz" in report["failed"]
    else:
        assert status == 1
        assert list(report["failed"]) == ["m.npz"]
        assert "pfields evaluate: m.npz: " in err
    assert "Traceback" not in err


def test_a_stopped_job_is_one_line_and_130_or_143(capsys):
    import concurrent.futures.process

    from pfields.cli._jobs import run_job
    from pfields.runner import Terminated

    def raising(error):
        def job():
            raise error

        return job

    cases = [
        (KeyboardInterrupt(), 130, "interrupted (Ctrl-C); finished work is kept"),
        (Terminated(), 143, "stopped by signal 15; finished work is kept"),
        (concurrent.futures.process.BrokenProcessPool(), 2, "error: a worker process died"),
    ]
    for error, status, message in cases:
        assert run_job("evaluate", raising(error)) == status
        err = capsys.readouterr().err
        assert err.startswith(f"pfields evaluate: {message}")
        assert err.count("\n") == 1
    with pytest.raises(pf.InvalidInputError):  # the rest is main()'s to map
        run_job("evaluate", raising(pf.InvalidInputError("bad")))


def test_the_command_maps_failures_through_main(folders, capsys, monkeypatch):
    import pfields.evaluation

    pred, gt = folders

    def out_of_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(pfields.cli.evaluate, "evaluate_paths", out_of_memory)
    status, _, err = run(capsys, pred, gt)
    assert status == 2
    assert err.startswith("pfields evaluate: error: not enough memory")
    assert pfields.evaluation.evaluate_paths is not out_of_memory


def test_rows_of_other_things_are_refused_by_name():
    from pfields import evaluation

    with pytest.raises(pf.InvalidTypeError, match="values must be a FieldErrors"):
        evaluation.csv_row("a", math.nan)
    with pytest.raises(pf.InvalidTypeError, match="name must be a str"):
        evaluation.csv_row(None, math.nan)
    with pytest.raises(pf.InvalidTypeError, match="row must be an evaluation Row"):
        evaluation.json_row({"name": "a"})


def test_a_mask_dir_that_is_no_path_is_named(folders):
    pred, gt = folders
    with pytest.raises(pf.InvalidTypeError, match="mask_dir must be a path"):
        pf.evaluation.evaluate_paths(pred, gt, mask_dir=3)
    with pytest.raises(pf.InvalidTypeError, match="threshold_deg must be a real number"):
        pf.evaluation.evaluate_paths(pred, gt, threshold_deg=[])
    with pytest.raises(pf.InvalidInputError, match="protocol must be one of"):
        pf.evaluation.evaluate_paths(pred, gt, protocol=np.array([]))
    with pytest.raises(pf.InvalidTypeError, match="on_row must be callable"):
        pf.evaluation.evaluate_paths(pred, gt, on_row=math.nan)


def test_threads_give_the_same_bytes(many, capsys):
    """Two threads (the default) and one give the same output, byte for byte, in order."""
    pred, gt = many
    outputs = {}
    for threads in ("1", "2", "5"):
        for form in ("--json", "--jsonl", "--csv"):
            status, out, err = run(capsys, pred, gt, form, "--protocol", "pooled",
                                   "--threads", threads)  # fmt: skip
            assert status == 1
            assert err.count("\n") == 1  # the malformed one, named
            outputs[threads, form] = out
    for form in ("--json", "--jsonl", "--csv"):
        assert outputs["2", form] == outputs["1", form] == outputs["5", form]
    names = [json.loads(line).get("name") for line in outputs["2", "--jsonl"].splitlines()]
    assert names[:-1] == [f"v{k:02d}.npz" for k in range(24)]


def test_pairs_run_on_threads_of_this_process(many, monkeypatch):
    import threading

    import pfields.evaluation as evaluation

    seen = set()
    real = evaluation._evaluate_one

    def spy(*arguments):
        seen.add(threading.current_thread().name.split("_")[0])
        return real(*arguments)

    monkeypatch.setattr(evaluation, "_evaluate_one", spy)
    pred, gt = many
    two = evaluation.evaluate_paths(pred, gt)
    assert seen == {"pfields-evaluate"}
    seen.clear()
    one = evaluation.evaluate_paths(pred, gt, threads=1)
    assert seen == {"MainThread"}
    assert one.as_dict() == two.as_dict()
    with pytest.raises(pf.InvalidInputError, match="threads must be a whole number in"):
        evaluation.evaluate_paths(pred, gt, threads=0)


def test_bad_thread_counts_are_usage_errors(many, capsys):
    pred, gt = many
    for bad in ("0", "65"):
        status, _, err = run(capsys, pred, gt, "--threads", bad)
        assert status == 2
        assert f"--threads must lie in [1, 64]; got {bad}" in err


def test_reused_arrays_give_the_api_numbers_and_are_dropped(many):
    import pfields.evaluation as evaluation

    pred, gt = many
    names = [f"v{k:02d}.npz" for k in range(24) if k != 5]
    for threads in (1, 2):
        result = evaluation.evaluate_paths(pred, gt, protocol="pooled", threads=threads)
        want = api_errors(pred, gt, names)
        assert result.errors == want
        for name in names:
            assert np.array_equal(result.errors[name].up_errors, want[name].up_errors)
        assert not hasattr(evaluation._local, "buffers")  # not kept after the run
    # a plain archive and a malformed file: load_any_field's results and messages
    np.savez(pred / "plain.npz", up=np.asarray(pf.load_field(gt / "v00.npz").up),
             latitude=np.asarray(pf.load_field(gt / "v00.npz").latitude))  # fmt: skip
    pf.save_field(gt / "plain.npz", pf.load_field(gt / "v00.npz"))
    row = evaluation._evaluate_one("plain.npz", pred / "plain.npz", gt / "plain.npz", None, 5.0,
                                   False, True)  # fmt: skip
    assert row.errors is not None
    assert row.errors.up_mean_deg == 0.0
    failed = evaluation._evaluate_one("v05.npz", pred / "v05.npz", gt / "v05.npz", None, 5.0,
                                      False, True)  # fmt: skip
    plain = evaluation._evaluate_one("v05.npz", pred / "v05.npz", gt / "v05.npz", None, 5.0,
                                     False, False)  # fmt: skip
    assert failed.failure == plain.failure
    assert "not a readable .npz" in str(failed.failure)
