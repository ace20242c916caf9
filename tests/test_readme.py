"""Every example in the README runs as written.

The README's fenced blocks are extracted and run: each command line of a ``sh`` block (with
``.venv/bin/`` meaning this venv's bin directory) in one scratch directory, in the README's
order, each with exit status 0; each ``python`` block as a script; each ``toml`` block parsed
by what reads it (the scenario example is the ``my_scenario.toml`` the commands fly). A block is
left out only where the README itself says why, in a ``<!-- readme-test: skip (...) -->``
comment right above it. The Makefile's ``demo`` recipe, the README's main job, is run too.

The examples run in groups that share no run or campaign directory (:func:`example_groups`),
each a test case of its own, so that the test workers share them out; within a group they run
in the README's order.
"""


import json
import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BIN = Path(sys.executable).parent
SKIP = re.compile(r"<!-- readme-test: skip \((.+)\) -->\s*$")

#: The cases of this file are independent (no module fixture): spread them over the workers
#: (tests/conftest.py keeps every other file's tests on one worker).
SPREAD_OVER_WORKERS = True


def blocks() -> list[tuple[str, str, str | None]]:
    """(language, text, skip reason) of every fenced block, in order."""
    out, lang, buf, skip, prev = [], None, [], None, ""
    for line in README.read_text(encoding="utf-8").splitlines():
        if lang is None and line.startswith("```"):
            lang, buf = line[3:].strip(), []
            m = SKIP.match(prev)
            skip = m.group(1) if m else None
        elif lang is not None and line.startswith("```"):
            out.append((lang, "\n".join(buf) + "\n", skip))
            lang = None
        elif lang is not None:
            buf.append(line)
        if line.strip():
            prev = line
    assert lang is None, "unclosed code block in README.md"
    return out


def commands(text: str) -> list[str]:
    """Command lines of a sh block: continuations joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", text)
    cmds = []
    for line in joined.splitlines():
        words = shlex.split(line, comments=True)
        if words:
            cmds.append(words)
    return cmds


def _run(words: list[str], cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    if words[0].startswith(".venv/bin/"):
        words = [str(BIN / words[0][len(".venv/bin/"):]), *words[1:]]
    # the package of this checkout (the venv's editable install is one; another worktree run with
    # the same venv is another), not whatever PYTHONPATH the caller had
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(words, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def test_every_block_is_accounted_for():
    """Only sh, python, toml and plain (layout) blocks; every skip says why."""
    for lang, _text, skip in blocks():
        assert lang in ("sh", "python", "toml", ""), lang
        assert skip is None or len(skip) > 20


def test_scenario_and_config_blocks_parse(tmp_path):
    from mjquad import control
    from mjquad.scenario import load_scenario_file
    from mjquad.scenario.disturbances import disturbances_from_dict
    from mjquad.scenario.timing import timing_from_dict

    tomls = [t for lang, t, skip in blocks() if lang == "toml" and skip is None]
    kinds = set()
    for t in tomls:
        d = tomllib.loads(t)
        if "vehicles" in d:
            kinds.add("scenario")
        elif "disturbances" in d:
            disturbances_from_dict(d["disturbances"])
            kinds.add("disturbances")
        elif "timing" in d:
            timing_from_dict(d["timing"])
            kinds.add("timing")
        elif "project" in d:
            assert list(d["project"]["entry-points"]) == [control.ENTRY_POINT_GROUP]
            kinds.add("entry point")
        else:
            pytest.fail(f"a toml block of unknown kind: {t[:80]!r}")
    assert kinds == {"scenario", "disturbances", "timing", "entry point"}
    scens = [t for t in tomls if "vehicles" in tomllib.loads(t)]
    for i, text in enumerate(scens):  # every scenario example loads as a file
        p = tmp_path / f"example{i}.toml"
        p.write_text(text)
        load_scenario_file(p)
    s = load_scenario_file(tmp_path / "example0.toml")  # the first is my_scenario.toml of the commands
    assert s.formation is not None and len(s.vehicles) == 3 and s.obstacles


def test_layout_block_names_files_that_exist():
    """The first word of each line of the Layout block is a path of this repository."""
    (layout,) = [t for lang, t, skip in blocks() if lang == "" and "mjquad/" in t]
    paths = [line.split()[0] for line in layout.splitlines() if line and not line[0].isspace()]
    assert len(paths) > 10
    for p in paths:
        assert (ROOT / p).exists(), p


#: A path the examples write and read (a run or campaign directory of the scratch directory).
EXAMPLE_PATH = re.compile(r"\b(?:runs|campaigns)/[A-Za-z0-9_.+-]+")


def examples() -> list[tuple[str, object, str]]:
    """Every runnable example in the README's order: ("sh", words) for each command line of a
    ``sh`` block, ("python", text) for each ``python`` block, each with its text."""
    out = []
    for lang, text, skip in blocks():
        if skip is not None:
            continue
        if lang == "sh":
            out.extend(("sh", words, shlex.join(words)) for words in commands(text))
        elif lang == "python":
            out.append(("python", text, text))
    return out


def example_groups() -> list[list[int]]:
    """The examples (indices into :func:`examples`) in groups that share no run or campaign
    directory: an example that names a directory an earlier one named joins that one's group
    (``mjquad render runs/mine`` runs after the ``--out runs/mine`` that writes it), so each
    group runs in the README's order in a scratch directory of its own, and the groups, which
    cannot see each other's files, run side by side on the test workers."""
    groups: list[list[int]] = []
    owner: dict[str, int] = {}
    for i, (_kind, _payload, text) in enumerate(examples()):
        paths = set(EXAMPLE_PATH.findall(text))
        joined = sorted({owner[p] for p in paths if p in owner})
        if joined:  # merge every group it touches into the first (kept in README order)
            g = joined[0]
            for other in joined[1:]:
                groups[g].extend(groups[other])
                groups[other] = []
            groups[g] = sorted(groups[g] + [i])
        else:
            g = len(groups)
            groups.append([i])
        for p in paths:
            owner[p] = g
        for p, o in list(owner.items()):
            if o in joined[1:]:
                owner[p] = g
    return [g for g in groups if g]


def _group_id(group: list[int]) -> str:
    kind, payload, _ = examples()[group[0]]
    words = payload[1:3] if kind == "sh" else ["python"]
    return "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", w) for w in words)[:40] + f"-{group[0]}"


def _check_mine(d: Path) -> None:
    m = json.loads((d / "runs" / "mine" / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["seed"] == 3 and (d / "runs" / "mine" / "video.mp4").exists()


#: What the commands promise is on disk, checked after the group that names the directory.
PROMISES = {
    "runs/mine": _check_mine,
    "campaigns/windy": lambda d: ("Identical physics: verified" in (d / "campaigns" / "windy" / "table.md").read_text()) or pytest.fail(
        "campaigns/windy/table.md does not say the physics was identical"),
    "campaigns/mine": lambda d: (d / "campaigns" / "mine" / "table.csv").exists() or pytest.fail("no campaigns/mine/table.csv"),
}


def test_the_examples_cover_run_compare_python_and_every_promise():
    """The examples hold a ``run``, a ``compare`` and a Python script, every directory one reads
    is one an earlier example of its group writes, and every promise above is checked by a group."""
    ex = examples()
    assert any(k == "sh" and w[1:2] == ["run"] for k, w, _ in ex) and any(k == "sh" and w[1:2] == ["compare"] for k, w, _ in ex)
    assert any(k == "python" for k, _, _ in ex)
    groups = example_groups()
    assert sorted(i for g in groups for i in g) == list(range(len(ex)))  # every example once
    assert any(len(g) > 1 for g in groups)  # the render of runs/mine goes with the run that writes it
    named = {p for g in groups for i in g for p in EXAMPLE_PATH.findall(ex[i][2])}
    assert set(PROMISES) <= named


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("group", example_groups(), ids=_group_id)
def test_sh_and_python_examples_run_as_written(group, tmp_path):
    """The commands run as from a clone's root: the scratch directory links the repository's
    read-only inputs (``tests/assets`` holds the README's example vehicle file) and holds the
    README's ``my_scenario.toml``; each example with exit status 0 (a script without a traceback)."""
    scen = [t for lang, t, skip in blocks() if lang == "toml" and skip is None and "vehicles" in tomllib.loads(t)][0]
    (tmp_path / "my_scenario.toml").write_text(scen)
    (tmp_path / "tests").symlink_to(ROOT / "tests", target_is_directory=True)
    ex = examples()
    for i in group:
        kind, payload, _ = ex[i]
        if kind == "sh":
            r = _run(payload, tmp_path)
            assert r.returncode == 0, f"{' '.join(payload)}: exit {r.returncode}\n{r.stderr[-3000:]}"
        else:
            script = tmp_path / f"readme_example_{i}.py"
            script.write_text(payload)
            r = _run([sys.executable, str(script)], tmp_path)
            assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-3000:]
    named = {p for i in group for p in EXAMPLE_PATH.findall(ex[i][2])}
    for path, check in PROMISES.items():
        if path in named:
            check(tmp_path)


@pytest.mark.slow
@pytest.mark.render
def test_the_makefile_demo_command_runs(tmp_path):
    """`make demo`'s recipe (the README's main job), run from a scratch directory."""
    mk = (ROOT / "Makefile").read_text()
    recipe = mk[mk.index("\ndemo:") + 1:].splitlines()[1].strip()
    words = shlex.split(recipe.replace("$(BIN)/", ".venv/bin/"))
    assert words[:2] == [".venv/bin/mjquad", "run"]
    r = _run(words, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "runs" / "demo"
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["video"].startswith("video.mp4")
    assert all((out / f).exists() for f in m["figures"].values())
