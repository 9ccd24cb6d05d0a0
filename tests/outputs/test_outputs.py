"""Output files (pdg_pin/outputs/writing.py): atomic, parents created, never a partial file,
never a silently overwritten report directory."""

from __future__ import annotations

import os
import stat

import pytest

from pdg_pin import InputError
from pdg_pin.outputs.writing import atomic_path, atomic_write, check_output_dir, check_output_file, staged_outputs


class Boom(RuntimeError):
    pass


def _entries(directory):
    return sorted(p.name for p in directory.iterdir())


def test_text_bytes_and_callable_content(tmp_path):
    assert atomic_write(tmp_path / "a.txt", "héllo").read_text(encoding="utf-8") == "héllo"
    assert atomic_write(tmp_path / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    assert atomic_write(tmp_path / "c.txt", lambda p: p.write_text("cb")).read_text() == "cb"
    assert _entries(tmp_path) == ["a.txt", "b.bin", "c.txt"]  # no temporary file left


def test_parent_directories_are_created(tmp_path):
    target = tmp_path / "deep" / "er" / "fig.png"
    atomic_write(target, b"png")
    assert target.read_bytes() == b"png"


def test_failed_write_leaves_no_file(tmp_path):
    def half_then_fail(path):
        path.write_text("partial")
        raise Boom("disk full")

    with pytest.raises(Boom):
        atomic_write(tmp_path / "out.json", half_then_fail)
    assert _entries(tmp_path) == []


def test_failed_write_keeps_the_previous_file(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old, complete")
    with pytest.raises(Boom):
        with atomic_path(target) as tmp:
            tmp.write_text("new, half")
            raise Boom
    assert target.read_text() == "old, complete"
    assert _entries(tmp_path) == ["out.json"]


def test_interrupt_leaves_no_temporary_file(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(tmp_path / "x.csv") as tmp:
            tmp.write_text("1,2")
            raise KeyboardInterrupt
    assert _entries(tmp_path) == []


def test_the_temporary_file_is_beside_the_target(tmp_path):
    # os.replace is atomic only within one file system: same directory.
    with atomic_path(tmp_path / "sub" / "x.txt") as tmp:
        assert tmp.parent == tmp_path / "sub"
        assert tmp.name.startswith(".x.txt.")
        tmp.write_text("x")


def test_output_gets_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write(tmp_path / "report.html", "<html/>")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # not mkstemp's private 0600


def test_target_that_is_a_directory_is_refused(tmp_path):
    (tmp_path / "fig.png").mkdir()
    with pytest.raises(InputError, match="is a directory"):
        atomic_write(tmp_path / "fig.png", b"")


def test_parent_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="cannot create directory"):
        atomic_write(tmp_path / "file" / "out.txt", "y")
    assert (tmp_path / "file").read_text() == "x"


def test_output_dir_messages_name_the_parameters(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.png").write_bytes(b"old")
    with pytest.raises(InputError, match=r"not empty; choose another out or pass force$") as caught:
        check_output_dir(out)
    assert (caught.value.parameter, caught.value.also) == ("out", ("force",))
    assert caught.value.render(lambda p: "--" + p).endswith("choose another --out or pass --force")
    assert check_output_dir(out, force=True) == out
    assert (out / "old.png").read_bytes() == b"old"  # force allows overwriting, it does not wipe
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        check_output_dir(tmp_path / "file", force=True)


# ----------------------------------------------------------------------------- checks before computing


def test_check_output_file_creates_nothing(tmp_path):
    assert check_output_file(tmp_path / "a" / "b" / "fig.png", what="plot") == tmp_path / "a" / "b" / "fig.png"
    assert _entries(tmp_path) == []  # neither the parents nor a probe file


@pytest.mark.parametrize(
    ("name", "message"),
    [("dir.html", "is a directory"), ("x.png", "must end in .html, .htm"), ("file/x.html", "is a file")],
)
def test_check_output_file_refusals(tmp_path, name, message):
    (tmp_path / "dir.html").mkdir()
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match=message):
        check_output_file(tmp_path / name, what="html", suffixes=(".html", ".htm"))
    assert _entries(tmp_path) == ["dir.html", "file"]


def test_check_output_file_unwritable_place():
    # /proc refuses new files even to root (os.access would say yes to root)
    with pytest.raises(InputError, match="cannot write html"):
        check_output_file("/proc/x.html", what="html")


def test_check_output_dir_creates_nothing(tmp_path):
    check_output_dir(tmp_path / "new" / "out")
    assert _entries(tmp_path) == []
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine").write_text("x")
    with pytest.raises(InputError, match="not empty"):
        check_output_dir(tmp_path / "full")
    check_output_dir(tmp_path / "full", force=True)
    assert _entries(tmp_path / "full") == ["mine"]


# ----------------------------------------------------------------------------- all or none


def test_staged_outputs_all_appear_together(tmp_path):
    with staged_outputs() as stage:
        stage.file(tmp_path / "sub" / "a.png").write_bytes(b"a")
        report = stage.directory(tmp_path / "report")
        (report / "r.json").write_text("{}")
        assert not (tmp_path / "sub").exists() and not (tmp_path / "report").exists()  # nothing in place yet
    assert (tmp_path / "sub" / "a.png").read_bytes() == b"a"
    assert _entries(tmp_path / "report") == ["r.json"]
    assert _entries(tmp_path) == ["report", "sub"]  # no temporary left


def test_staged_outputs_keep_the_suffix(tmp_path):
    with staged_outputs() as stage:
        tmp = stage.file(tmp_path / "fig.svg")
        assert tmp.suffix == ".svg"  # writers choose the format by it
        tmp.write_text("<svg/>")


def test_staged_outputs_none_on_failure(tmp_path):
    (tmp_path / "old.png").write_bytes(b"old")
    with pytest.raises(Boom):
        with staged_outputs() as stage:
            stage.file(tmp_path / "old.png").write_bytes(b"new")
            stage.file(tmp_path / "deep" / "b.html").write_text("b")
            (stage.directory(tmp_path / "out") / "r.json").write_text("{}")
            raise Boom
    assert _entries(tmp_path) == ["old.png"] and (tmp_path / "old.png").read_bytes() == b"old"


def test_staged_directory_into_an_existing_one_keeps_other_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    (out / "report.json").write_text("old")
    with staged_outputs() as stage:
        (stage.directory(out, force=True) / "report.json").write_text("new")
    assert _entries(out) == ["mine.txt", "report.json"]
    assert (out / "report.json").read_text() == "new" and (out / "mine.txt").read_text() == "keep"


# ----------------------------------------------------------------------------- claims and leftovers


def _dead_pid() -> int:
    """The id of a process that has exited (and been reaped)."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_claimed_out_refuses_a_second_run(tmp_path):
    from pdg_pin.outputs.writing import Staging

    first, second = Staging(), Staging()
    (first.directory(tmp_path / "out") / "report.json").write_text("{'mine': 1}")
    with pytest.raises(InputError, match=rf"another pdg run \(pid {os.getpid()}\) is writing into"):
        second.directory(tmp_path / "out")
    with pytest.raises(InputError, match="another pdg run"):
        check_output_dir(tmp_path / "out")  # the early check says so too, before any computation
    first.commit()
    assert (tmp_path / "out" / "report.json").read_text() == "{'mine': 1}"
    with pytest.raises(InputError, match="not empty"):  # the same run, once the first is done
        Staging().directory(tmp_path / "out")
    second.discard()
    assert _entries(tmp_path) == ["out"]  # no lock, no staging left


def test_a_failed_claim_removes_the_parents_it_made(tmp_path):
    with pytest.raises(Boom):
        with staged_outputs() as stage:
            stage.directory(tmp_path / "a" / "b" / "out")
            assert (tmp_path / "a" / "b" / ".out.pdg-lock").is_file()
            raise Boom
    assert _entries(tmp_path) == []


def test_leftovers_of_a_dead_run_are_swept(tmp_path):
    from pdg_pin.outputs._temporaries import HOST as _HOST
    from pdg_pin.outputs.writing import sweep_leftovers

    dead, alive = _dead_pid(), os.getpid()
    (tmp_path / f".out.pdg-{_HOST}-{dead}.abc123.tmp").mkdir()
    (tmp_path / f".out.pdg-{_HOST}-{dead}.abc123.tmp" / "report.json").write_text("{}")
    (tmp_path / f".fig.png.pdg-{_HOST}-{dead}.x_y.tmp.png").write_bytes(b"png")
    (tmp_path / ".out.pdg-lock").write_text(f"{_HOST} {dead}\n")
    keep = [
        f".out.pdg-{_HOST}-{alive}.def456.tmp",  # a live run's (this process)
        f".out.pdg-00000000-{dead}.ghi789.tmp",  # another host's: its pid means nothing here
        ".out.tmp",
        "out.pdg-lock",
    ]  # not names pdg_pin makes
    for name in keep:
        (tmp_path / name).write_text("keep")
    assert check_output_dir(tmp_path / "out") == tmp_path / "out"
    assert _entries(tmp_path) == sorted([*keep, f".fig.png.pdg-{_HOST}-{dead}.x_y.tmp.png"])
    check_output_file(tmp_path / "fig.png", what="plot")
    assert _entries(tmp_path) == sorted(keep)
    assert sweep_leftovers(tmp_path / "out") == []


def test_a_live_lock_is_kept_and_an_empty_old_one_swept(tmp_path):
    from pdg_pin.outputs._temporaries import HOST as _HOST

    lock = tmp_path / ".out.pdg-lock"
    lock.write_text(f"{_HOST} {os.getpid()}\n")
    with pytest.raises(InputError, match="another pdg run"):
        check_output_dir(tmp_path / "out")
    lock.write_text("")
    with pytest.raises(InputError, match="another pdg run"):  # being written by its owner
        check_output_dir(tmp_path / "out")
    os.utime(lock, (0, 0))  # empty since 1970: its owner died before writing it
    check_output_dir(tmp_path / "out")
    assert not lock.exists()


@pytest.mark.parametrize("check", ["dir", "file"])
def test_a_dangling_symlink_and_an_empty_name_are_refused_up_front(tmp_path, check):
    (tmp_path / "link").symlink_to(tmp_path / "nowhere" / "x")
    refuse = (lambda p: check_output_dir(p)) if check == "dir" else (lambda p: check_output_file(p, what="plot"))
    with pytest.raises(InputError, match=r"symbolic link to .*nowhere/x', which does not exist"):
        refuse(tmp_path / "link")
    with pytest.raises(InputError, match="is empty"):
        refuse("")
    assert _entries(tmp_path) == ["link"]
