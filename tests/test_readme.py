"""Every example in the README runs as written.

The README's fenced blocks are extracted and run: each command line of a ``sh`` block (with
``.venv/bin/`` meaning this venv's bin directory) in one scratch directory, in the README's
order, each with exit status 0; each ``python`` block as a script; each ``toml`` block parsed
by what reads it (the scenario example is the ``my_scenario.toml`` the commands fly). A block is
left out only where the README itself says why, in a ``<!-- readme-test: skip (...) -->``
comment right above it. The Makefile's ``demo`` recipe, the README's main job, is run too.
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
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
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

    tomls = [t for lang, t, skip in blocks() if lang == "toml" and skip is None]
    kinds = set()
    for t in tomls:
        d = tomllib.loads(t)
        if "vehicles" in d:
            kinds.add("scenario")
        elif "disturbances" in d:
            disturbances_from_dict(d["disturbances"])
            kinds.add("disturbances")
        elif "project" in d:
            assert list(d["project"]["entry-points"]) == [control.ENTRY_POINT_GROUP]
            kinds.add("entry point")
        else:
            pytest.fail(f"a toml block of unknown kind: {t[:80]!r}")
    assert kinds == {"scenario", "disturbances", "entry point"}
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


@pytest.mark.slow
@pytest.mark.render
def test_sh_and_python_examples_run_as_written(tmp_path):
    """The commands run as from a clone's root: the scratch directory links the repository's
    read-only inputs (``tests/assets`` holds the README's example vehicle file)."""
    scen = [t for lang, t, skip in blocks() if lang == "toml" and skip is None and "vehicles" in tomllib.loads(t)][0]
    (tmp_path / "my_scenario.toml").write_text(scen)
    (tmp_path / "tests").symlink_to(ROOT / "tests", target_is_directory=True)
    ran = []
    for lang, text, skip in blocks():
        if skip is not None:
            continue
        if lang == "sh":
            for words in commands(text):
                r = _run(words, tmp_path)
                assert r.returncode == 0, f"{' '.join(words)}: exit {r.returncode}\n{r.stderr[-3000:]}"
                ran.append(words)
        elif lang == "python":
            script = tmp_path / f"readme_example_{len(ran)}.py"
            script.write_text(text)
            r = _run([sys.executable, str(script)], tmp_path)
            assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-3000:]
            ran.append(["python", script.name])
    assert any(w[1:2] == ["run"] for w in ran) and any(w[1:2] == ["compare"] for w in ran) and any(w[0] == "python" for w in ran)
    # what the commands promise is on disk
    m = json.loads((tmp_path / "runs" / "mine" / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["seed"] == 3 and (tmp_path / "runs" / "mine" / "video.mp4").exists()
    assert "Identical physics: verified" in (tmp_path / "campaigns" / "windy" / "table.md").read_text()
    assert (tmp_path / "campaigns" / "mine" / "table.csv").exists()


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
