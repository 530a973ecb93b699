"""`jaxwarp batch`'s job model: files, folders, globs and CSV manifests become jobs whose outputs
mirror the inputs; bad entries become failed jobs, clashes an error; the settings digest."""

import os

import pytest

from jaxwarp.batch import BatchError, Job, collect_jobs, job_settings, settings_hash


def _touch(path):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(b"x")
    return str(path)


def test_files_folders_and_globs_mirror_their_names(tmp_path):
    a = _touch(tmp_path / "card" / "a.mp4")
    _touch(tmp_path / "card" / "day2" / "b.MOV")
    _touch(tmp_path / "card" / "notes.txt")
    _touch(tmp_path / "card" / ".hidden.mp4")
    c = _touch(tmp_path / "loose" / "c.mkv")
    _touch(tmp_path / "globbed" / "x1.mp4")
    _touch(tmp_path / "globbed" / "x1.mp4.json")
    _touch(tmp_path / "globbed" / "sub" / "x2.mp4")
    out = tmp_path / "out"
    jobs = collect_jobs([str(tmp_path / "card"), c, str(tmp_path / "globbed" / "**" / "x*.mp4")],
                        str(out))
    assert [j.key for j in jobs] == ["a.mp4", "day2/b.MOV", "c.mkv", "sub/x2.mp4", "x1.mp4"]
    assert jobs[0].input == a and jobs[0].output == str(out / "a.mp4")
    assert jobs[1].output == str(out / "day2" / "b.MOV")
    assert all(j.error is None for j in jobs)


def test_missing_file_empty_folder_and_empty_glob_are_failed_jobs(tmp_path):
    (tmp_path / "empty").mkdir()
    jobs = collect_jobs([str(tmp_path / "gone.mp4"), str(tmp_path / "empty"),
                         str(tmp_path / "*.mov")], str(tmp_path / "out"))
    assert [j.error for j in jobs] == [
        f"cannot read {tmp_path / 'gone.mp4'}: no such file",
        f"folder {tmp_path / 'empty'} holds no videos (.mp4, .mov, .m4v, .mkv, .avi, .webm)",
        f"{tmp_path / '*.mov'} matches no video",
    ]


def test_two_inputs_with_one_output_name_is_an_error(tmp_path):
    a = _touch(tmp_path / "x" / "clip.mp4")
    b = _touch(tmp_path / "y" / "clip.mp4")
    with pytest.raises(BatchError, match="same output clip.mp4"):
        collect_jobs([a, b], str(tmp_path / "out"))


def test_output_folder_equal_to_the_input_folder_is_an_error(tmp_path):
    a = _touch(tmp_path / "clip.mp4")
    with pytest.raises(BatchError, match="is the input itself"):
        collect_jobs([a], str(tmp_path))


def test_csv_manifest_gives_per_file_focal_mode_and_output(tmp_path):
    _touch(tmp_path / "clips" / "a.mp4")
    _touch(tmp_path / "clips" / "b.mp4")
    _touch(tmp_path / "clips" / "c.mp4")
    csv = tmp_path / "clips" / "list.csv"
    csv.write_text("input,output,fov,focal_px,mode\n"
                   "a.mp4,,103,,\n"
                   "b.mp4,fixed/b_out.mp4,,800,sequential\n"
                   "c.mp4,,abc,,\n"
                   "d.mp4,,,,window\n")
    jobs = collect_jobs([str(csv)], str(tmp_path / "out"))
    assert [j.key for j in jobs] == ["a.mp4", "fixed/b_out.mp4", "c.mp4", "d.mp4"]
    assert jobs[0].overrides == {"fov": 103.0} and jobs[0].input == str(tmp_path / "clips/a.mp4")
    assert jobs[1].overrides == {"focal_px": 800.0, "mode": "sequential"}
    assert jobs[2].error == "manifest list.csv line 4: fov is not a number: 'abc'"
    assert jobs[3].overrides == {"mode": "window"} and jobs[3].error is None  # missing: the worker


def test_csv_manifest_with_an_unknown_column_is_an_error(tmp_path):
    csv = tmp_path / "list.csv"
    csv.write_text("input,fcal\na.mp4,3\n")
    with pytest.raises(BatchError, match=r"unknown column\(s\) \['fcal'\]"):
        collect_jobs([str(csv)], str(tmp_path / "out"))


def test_csv_row_with_two_focals_or_a_bad_mode_fails_alone(tmp_path):
    csv = tmp_path / "list.csv"
    csv.write_text("input,fov,focal_35mm,mode\na.mp4,100,16,\nb.mp4,,,fast\n")
    a, b = collect_jobs([str(csv)], str(tmp_path / "out"))
    assert "give the focal one way only" in a.error
    assert "mode must be one of full, window, sequential, per_frame, got 'fast'" in b.error


def test_settings_take_the_csv_focal_over_the_flags_and_hash_stably():
    flags = {"method": "ours", "mode": "full", "fov": 110.0, "focal_px": None, "crf": 18,
             "set": {"rows": 7, "cols": 9}, "quiet": True, "inputs": ["ignored"]}
    job = Job("a.mp4", "/in/a.mp4", "/out/a.mp4", {"focal_px": 900.0, "mode": "window"})
    s = job_settings(flags, job)
    assert (s["fov"], s["focal_px"], s["mode"]) == (None, 900.0, "window")
    assert "quiet" not in s and "inputs" not in s
    plain = job_settings(flags, Job("b.mp4", "/in/b.mp4", "/out/b.mp4"))
    assert plain["fov"] == 110.0 and plain["mode"] == "full"
    reordered = dict(flags, set={"cols": 9, "rows": 7})
    assert settings_hash(job_settings(reordered, job)) == settings_hash(s)
    assert settings_hash(job_settings(dict(flags, crf=20), job)) != settings_hash(s)
