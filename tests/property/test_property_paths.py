"""Property tests of the output-path checks: any spelling of an input is refused, distinct files pass."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mario_fg.commands.options import check_paths
from mario_fg.errors import InputError

SETTINGS = settings(max_examples=30, derandomize=True, database=None, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def spellings(draw) -> list[str]:
    """Steps that turn ``DIR/a/in.h5`` into another path naming the same file."""
    return draw(st.lists(st.sampled_from(["dot", "up", "double_slash", "symlink_dir", "symlink_file", "hard_link"]), min_size=1, max_size=4))


def _spell(root: Path, steps: list[str]) -> Path:
    """Another name for ``root/a/in.h5`` built from ``steps`` (links are made on disk)."""
    folder, name = str(root / "a"), "in.h5"
    for k, step in enumerate(steps):
        if step == "dot":
            folder = folder + "/."
        elif step == "up":
            folder = folder + "/../a"
        elif step == "double_slash":
            folder = folder + "/"
        elif step == "symlink_dir":
            link = root / f"dir_link_{k}"
            if not link.exists():
                link.symlink_to(Path(folder).resolve(), target_is_directory=True)
            folder = str(link)
        elif step == "symlink_file":
            link = Path(folder) / f"file_link_{k}.h5"
            if not os.path.lexists(link):
                link.symlink_to(Path(folder, name).resolve())
            name = link.name
        elif step == "hard_link":
            link = Path(folder) / f"hard_{k}.h5"
            if not link.exists():
                os.link(Path(folder, name).resolve(), link)
            name = link.name
    return Path(folder + "/" + name)


@SETTINGS
@given(steps=spellings())
def test_every_spelling_of_an_input_is_refused_as_an_output(tmp_path_factory, steps):
    root = tmp_path_factory.mktemp("paths")
    (root / "a").mkdir()
    (root / "a" / "in.h5").write_bytes(b"data")
    out = _spell(root, steps)
    with pytest.raises(InputError, match="is the input"):
        check_paths({"recording": str(root / "a" / "in.h5")}, {"--out": str(out)})
    with pytest.raises(InputError, match="is the same file as"):
        check_paths({}, {"--out": str(root / "a" / "in.h5"), "--tum": str(out)})
    assert (root / "a" / "in.h5").read_bytes() == b"data"


@SETTINGS
@given(names=st.lists(st.text(alphabet="abcxyz_-.", min_size=1, max_size=8).filter(lambda s: s not in (".", "..")), min_size=2, max_size=4, unique=True))
def test_distinct_files_are_accepted(tmp_path_factory, names):
    root = tmp_path_factory.mktemp("paths")
    (root / "in.h5").write_bytes(b"data")
    outputs = {f"--o{k}": str(root / "out" / f"{n}.tum") for k, n in enumerate(names) if f"{n}.tum" != "in.h5"}
    check_paths({"recording": str(root / "in.h5")}, outputs)
    assert not (root / "out").exists() or list((root / "out").iterdir()) == []  # the check writes nothing
