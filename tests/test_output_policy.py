"""The output and resume policy's edges (``sims.output.policy``) that the commands' own tests do not reach: what
a refusal shows, which folders ``clear`` removes, what the manifest keeps, and numbered names in several folders.

tests/test_outputs_and_resume.py tests the policy on every command; these are its unit tests, fast enough
for the module's mutation run (``tools/mutation.py sims.output.policy``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sims.output import policy
from sims.output.policy import MANIFEST, CommandOutputs, OutputRefused

TOY = CommandOutputs("toy", "toy run", fixed=("a.json",), patterns=(r"run-[0-9]/c-[0-9]+\.bin",),
                     resumable=("a.json",), budgets=(("n", "--n"),))
#: a command without --resume (sims.fly's kind of folder writer): its refusal must not offer --resume
ONCE = CommandOutputs("once", "drawing", fixed=("f.png",))


def refusal(call, *args, **kwargs) -> str:
    with pytest.raises(OutputRefused) as refused:
        call(*args, **kwargs)
    return str(refused.value)


def test_holds_says_whether_the_folder_has_the_commands_files(tmp_path):
    assert not TOY.holds(tmp_path)
    (tmp_path / "other.txt").write_text("a user's")
    assert not TOY.holds(tmp_path)
    (tmp_path / "a.json").write_text("{}")
    assert TOY.holds(tmp_path)


def test_a_refusal_names_the_first_three_files_and_marks_the_rest(tmp_path):
    names = ["f.png", "g.png", "h.png", "i.png"]
    many = CommandOutputs("many", "figure set", fixed=tuple(names))
    for name in names[:3]:
        (tmp_path / name).write_text("x")
    assert refusal(policy.check_folder, many, tmp_path) == (
        f"--out {tmp_path} holds a figure set (f.png, g.png, h.png); pass --overwrite to replace it, "
        f"or choose another --out")
    (tmp_path / "i.png").write_text("x")
    assert "(f.png, g.png, h.png, ...); pass --overwrite" in refusal(policy.check_folder, many, tmp_path)


def test_a_command_without_resume_does_not_offer_it(tmp_path):
    (tmp_path / "f.png").write_text("x")
    assert refusal(policy.check_folder, ONCE, tmp_path) == (
        f"--out {tmp_path} holds a drawing (f.png); pass --overwrite to replace it, or choose another --out")


def test_check_file_refuses_a_file_it_cannot_write_naming_it(tmp_path):
    # /proc/version exists and refuses a write even to root: the real write test, not the permission bits
    message = refusal(policy.check_file, Path("/proc/version"), overwrite=True, what="metrics")
    assert message.startswith("cannot write metrics /proc/version: ") and "\n" not in message
    assert policy.check_file(tmp_path / "m.json", overwrite=False, what="metrics") == tmp_path / "m.json"
    assert not (tmp_path / "m.json").exists()  # the write test leaves nothing behind


def test_a_different_resumed_run_is_told_how_to_start_afresh(tmp_path):
    stored, requested = {"seed": 1}, {"seed": 2}
    assert refusal(policy.check_resumed, TOY, tmp_path, stored, requested) == (
        f"--resume: {tmp_path} holds a different toy run (seed: 1 there, 2 here); resume it with the same "
        f"settings, or choose another --out or pass --overwrite")
    no_overwrite = CommandOutputs("t", "study", fixed=("a.json",), resumable=("a.json",), flag="--folder",
                                  overwrite=False)
    assert refusal(policy.check_resumed, no_overwrite, tmp_path, stored, requested).endswith(
        "resume it with the same settings, or choose another --folder")


def test_a_long_value_in_a_refusal_is_cut_at_sixty_characters(tmp_path):
    sixty = "x" * 58  # json.dumps adds the two quotes: 60 characters, shown whole
    sixty_one = "y" * 59  # 61: cut to 57 and "..."
    message = refusal(policy.check_resumed, TOY, tmp_path, {"k": sixty}, {"k": sixty_one})
    assert f'(k: "{sixty}" there, "{"y" * 56}... here)' in message


def test_clear_removes_nested_folders_it_emptied_but_never_the_folder_itself(tmp_path):
    deep = CommandOutputs("deep", "deep run", fixed=("x/y/z.bin", "top.json"))
    (tmp_path / "x" / "y").mkdir(parents=True)
    (tmp_path / "x" / "y" / "z.bin").write_text("z")
    (tmp_path / "top.json").write_text("{}")
    assert policy.clear(deep, tmp_path) == ["top.json", "x/y/z.bin"]
    assert tmp_path.is_dir() and list(tmp_path.iterdir()) == []  # x/y and then x emptied: gone; the folder stays


def test_clear_of_a_folder_written_before_the_manifest_was_kept(tmp_path):
    (tmp_path / "a.json").write_text("{}")  # the command's fixed name, no manifest: an earlier release's folder
    assert policy.clear(TOY, tmp_path) == ["a.json"]
    assert list(tmp_path.iterdir()) == []


def test_record_adds_and_keeps_what_it_recorded_before(tmp_path):
    folder = tmp_path / "new" / "results"  # record makes the folder and its parents
    policy.record(TOY, folder, ["later.png"])  # recorded before it is drawn
    (folder / "a.json").write_text("{}")
    policy.record(TOY, folder)
    assert policy.recorded(TOY, folder) == ["a.json", "later.png"]
    (folder / "later.png").write_text("drawn")
    assert TOY.found(folder) == ["a.json", "later.png"]


@pytest.mark.parametrize("text, recorded", [
    ("{}", []),
    ('{"files": ["old.md"], "commands": {"toy": ["a.json"]}}', ["a.json"]),  # the current form wins
    ('{"files": ["old.md"]}', []),  # an earlier release's: sims.reproduce's, not toy's
])
def test_a_manifest_is_read_in_its_current_form_first(tmp_path, text, recorded):
    (tmp_path / MANIFEST).write_text(text)
    assert policy.recorded(TOY, tmp_path) == recorded


def test_numbered_names_are_found_in_every_folder_their_pattern_names(tmp_path):
    for name in ("run-1/c-1.bin", "run-2/c-7.bin", "run-2/c-8.bin", "run-x/c-1.bin", "run-3/mine.txt"):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text("x")
    assert TOY.found(tmp_path) == ["run-1/c-1.bin", "run-2/c-7.bin", "run-2/c-8.bin"]
    policy.clear(TOY, tmp_path)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == [
        "run-3", "run-3/mine.txt", "run-x", "run-x/c-1.bin"]
